//! report.html from a real run of the small phantom: its structure (every section, every image inline,
//! nothing fetched from the network), and then the page opened in headless Chromium.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The sections report.html must have, by id.
const SECTIONS: [&str; 7] = ["inputs", "coverage", "profile", "patches", "polyps", "timings", "frames"];

/// One run with frames (small and sparse, to stay fast) shared by the tests of this file.
fn run_folder() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("flyover-cli-html-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let output = Command::new(env!("CARGO_BIN_EXE_flyover"))
            .args([
                "run",
                "--phantom",
                "small",
                "--frame-step",
                "4",
                "--image-size",
                "48",
                "--quiet",
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        dir
    })
}

fn html() -> String {
    std::fs::read_to_string(run_folder().join("report.html")).unwrap()
}

/// The values of `attribute="..."` on every `<tag` of `html`.
fn attributes(html: &str, tag: &str, attribute: &str) -> Vec<String> {
    html.split(&format!("<{tag}"))
        .skip(1)
        .map(|element| {
            let element = &element[..element.find('>').unwrap()];
            let start = element.find(&format!(" {attribute}=\"")).unwrap() + attribute.len() + 3;
            element[start..][..element[start..].find('"').unwrap()].to_owned()
        })
        .collect()
}

#[test]
fn report_html_is_one_self_contained_page_with_every_section() {
    let html = html();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    let ids = attributes(&html, "section", "id");
    assert_eq!(ids, SECTIONS, "every section, in order");
    assert!(!html.contains("http://") && !html.contains("https://"), "nothing from the network");
    assert!(!html.contains("<script") && !html.contains("<link"), "no script, no external stylesheet");

    // Every frame written to frames/ is on the page, as an inline PNG.
    let frames = std::fs::read_dir(run_folder().join("frames")).unwrap().count();
    let sources = attributes(&html, "img", "src");
    assert!(frames > 0);
    assert_eq!(sources.len(), frames, "one thumbnail per still frame");
    for src in &sources {
        // "iVBORw0KGgo" is the base64 of the PNG signature.
        assert!(src.starts_with("data:image/png;base64,iVBORw0KGgo"), "{}", &src[..40.min(src.len())]);
    }

    // Table 1 and the plot hold the run's own figures.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_folder().join("report.json")).unwrap()).unwrap();
    let coverage = &report["stages"]["coverage"];
    for key in
        [&coverage["flythrough"]["antegrade"], &coverage["flyover"]["both"], &coverage["flyover_union_0_90"]]
    {
        let cell = format!(">{:.2}</td>", key.as_f64().unwrap());
        assert!(html.contains(&cell), "no cell {cell}");
    }
    let navigations = attributes(&html, "path class=\"profile\"", "data-navigation");
    assert_eq!(
        navigations,
        ["flyover", "flyover_0_90", "flythrough_antegrade", "flythrough_retrograde", "flythrough_both"]
    );
    for d in attributes(&html, "path class=\"profile\"", "d") {
        assert!(d.starts_with('M') && d.matches('L').count() > 10, "a line along the colon: {d}");
    }
    let polyps = coverage["polyps"].as_array().unwrap();
    assert!(!polyps.is_empty(), "the phantom has polyps");
    let polyp_section = &html[html.find("<section id=\"polyps\"").unwrap()..];
    let rows = polyp_section[..polyp_section.find("</section>").unwrap()].matches("<tr>").count();
    assert_eq!(rows, polyps.len() + 1, "a header and one row per polyp");
    for stage in ["segment", "centerline", "mesh", "coverage", "render"] {
        assert!(html.contains(&format!("<tr><td>{stage}</td>")), "timing row {stage}");
    }
}

/// Headless Chromium, or a failure saying how to get it: the browser test never passes without a browser.
fn chromium() -> PathBuf {
    let found = std::env::var_os("PATH")
        .into_iter()
        .flat_map(|paths| std::env::split_paths(&paths).collect::<Vec<_>>())
        .flat_map(|dir| ["chromium", "chromium-browser"].map(|name| dir.join(name)))
        .find(|candidate| candidate.is_file());
    found.unwrap_or_else(|| {
        panic!(
            "chromium is not installed, and the report.html browser test needs it: install Debian's package \
             (`apt-get install -y chromium`; .ci/run does this when it runs as root)"
        )
    })
}

/// Runs Chromium headless on `page` with `extra` arguments, its own profile folder, and a time limit;
/// returns stdout and stderr.
fn headless(page: &Path, extra: &[&str]) -> (String, String) {
    let profile = page.with_extension("profile");
    // Output goes to files, not pipes: Chromium's log easily outgrows a pipe's buffer, and a child blocked
    // on a full pipe that nobody reads until it exits never exits.
    let (out_path, err_path) = (page.with_extension("stdout.txt"), page.with_extension("stderr.txt"));
    let mut child = Command::new(chromium())
        .args(["--headless", "--disable-gpu", "--no-sandbox", "--enable-logging=stderr", "--v=0"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > std::time::Duration::from_secs(90) {
            child.kill().unwrap();
            panic!("chromium did not finish {} within 90 s", page.display());
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let read = |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
    let (stdout, stderr) = (read(&out_path), read(&err_path));
    assert!(status.success(), "chromium failed: {stderr}");
    let _ = std::fs::remove_dir_all(&profile);
    (stdout, stderr)
}

/// A script run once the page has loaded: it counts images that did not decode, plot lines with no extent
/// and sections that laid out empty, and writes the counts into the DOM for `--dump-dom` to show.
const PROBE: &str = r##"<script>
window.addEventListener("load", () => {
  const images = [...document.images];
  const broken = images.filter(i => !(i.complete && i.naturalWidth > 0));
  const lines = [...document.querySelectorAll("#profile path.profile")];
  const flat = lines.filter(p => { const b = p.getBBox(); return !(b.width > 0 && b.height > 0); });
  const empty = [...document.querySelectorAll("section")].filter(s => s.getBoundingClientRect().height <= 0);
  const probe = document.createElement("pre");
  probe.id = "probe";
  probe.textContent = `sections=${document.querySelectorAll("section").length} empty=${empty.length} ` +
    `images=${images.length} broken=${broken.length} lines=${lines.length} flat=${flat.length}`;
  document.body.appendChild(probe);
});
</script>"##;

/// `page` with the probe (and `extra` markup) before `</body>`, written next to the run's outputs, loaded in
/// Chromium: the probe's line and the browser's log.
fn probe(name: &str, page: &str, extra: &str) -> (String, String) {
    let path = run_folder().join(name);
    std::fs::write(&path, page.replace("</body>", &format!("{PROBE}{extra}</body>"))).unwrap();
    let (dom, log) = headless(&path, &["--virtual-time-budget=10000", "--dump-dom"]);
    let start = dom.find("<pre id=\"probe\">").unwrap_or_else(|| panic!("the probe never ran: {dom:.2000}"));
    let line = &dom[start + "<pre id=\"probe\">".len()..];
    (line[..line.find("</pre>").unwrap()].to_owned(), log)
}

#[test]
fn report_html_renders_in_chromium_with_every_image_decoded_and_no_script_error() {
    let html = html();
    let images = html.matches("<img ").count();
    let (line, log) = probe("probe.html", &html, "");
    let expected = format!("sections={} empty=0 images={images} broken=0 lines=5 flat=0", SECTIONS.len());
    assert_eq!(line, expected, "chromium's view of report.html");
    assert!(!log.contains("Uncaught"), "a script error on the page:\n{log}");

    // The same checks fail when the page is broken: one image's bytes spoiled, and a script that throws.
    let spoiled = html.replacen("base64,iVBORw0KGgo", "base64,AAAAAAAAAAA", 1);
    let (line, log) = probe("probe-spoiled.html", &spoiled, "<script>noSuchFunction();</script>");
    assert!(line.contains(&format!("images={images} broken=1 ")), "a spoiled image is caught: {line}");
    assert!(log.contains("Uncaught"), "a thrown error shows in the log:\n{log}");

    // And the page as a user sees it: a full-size screenshot with something drawn on it.
    let shot = run_folder().join("report.png");
    let page = run_folder().join("report.html");
    headless(&page, &[&format!("--screenshot={}", shot.display()), "--window-size=1280,2000"]);
    let image = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(image.dimensions(), (1280, 2000));
    let first = *image.get_pixel(0, 0);
    let differing = image.pixels().filter(|p| **p != first).count();
    assert!(differing > 1280 * 2000 / 50, "the screenshot is nearly blank: {differing} pixels differ");
}
