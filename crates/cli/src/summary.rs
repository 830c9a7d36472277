//! The figures `flyover run` ends with: per-stage wall times (from `report.json`'s `stages.*.seconds`),
//! peak memory, and the coverage rows of the paper's Table 1. The same figures go into report.html.

use std::fmt::Write;

use flyover_coverage::CoverageReport;
use serde_json::Value;

/// The stages of `report.json`, in pipeline order.
const STAGES: [&str; 8] = ["segment", "centerline", "mesh", "rings", "split", "camera", "render", "coverage"];

/// One row of the timing table.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Timing {
    /// The stage (`report.json` key) or the CLI's own step (`load`, `write`).
    pub(crate) stage: &'static str,
    /// Wall time, s.
    pub(crate) seconds: f64,
    /// Whether the stage came from the cache (`stages.<stage>.cached`).
    pub(crate) cached: bool,
}

/// `stages.<stage>.seconds` of every stage in `report` that ran, in pipeline order.
pub(crate) fn stage_timings(report: &Value) -> Vec<Timing> {
    STAGES
        .iter()
        .filter_map(|&stage| {
            let seconds = report["stages"][stage]["seconds"].as_f64()?;
            let cached = report["stages"][stage]["cached"].as_bool().unwrap_or(false);
            Some(Timing { stage, seconds, cached })
        })
        .collect()
}

/// This process's peak resident memory (`VmHWM` of `/proc/self/status`), bytes; `None` off Linux.
pub(crate) fn peak_memory_bytes() -> Option<u64> {
    parse_vm_hwm(&std::fs::read_to_string("/proc/self/status").ok()?)
}

/// The `VmHWM:   1234 kB` line, in bytes.
fn parse_vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    let kib = line.trim().strip_suffix("kB")?.trim().parse::<u64>().ok()?;
    Some(kib * 1024)
}

/// `1.5 GiB`, `312.0 MiB`.
pub(crate) fn format_bytes(bytes: u64) -> String {
    let mib = bytes as f64 / (1024.0 * 1024.0);
    match mib >= 1024.0 {
        true => format!("{:.2} GiB", mib / 1024.0),
        false => format!("{mib:.1} MiB"),
    }
}

/// The timing table: the CLI's `load` first, then the stages (those loaded from the cache marked), `write`
/// and the total, then peak memory.
pub(crate) fn timing_table(rows: &[Timing], total_seconds: f64, peak_bytes: Option<u64>) -> String {
    let mut s = String::from("stage              seconds\n");
    for row in rows {
        let from = if row.cached { "  (from the cache)" } else { "" };
        let _ = writeln!(s, "{:<16} {:>9.3}{from}", row.stage, row.seconds);
    }
    let _ = writeln!(s, "{:<16} {total_seconds:>9.3}", "total");
    let peak = peak_bytes.map_or_else(|| "unknown (no /proc/self/status)".to_owned(), format_bytes);
    let _ = writeln!(s, "peak memory (VmHWM): {peak}");
    s
}

/// The coverage rows: fly-through and fly-over × antegrade / retrograde / both, and the fly-over's
/// 0° ∪ 90° union; then the flagged patches and the methods' agreement.
pub(crate) fn coverage_table(c: &CoverageReport) -> String {
    let mut s = String::from("coverage, %          antegrade  retrograde      both\n");
    for (name, d) in [("fly-through", &c.flythrough), ("fly-over", &c.flyover)] {
        let _ = writeln!(s, "{name:<20} {:>9.2}  {:>10.2}  {:>8.2}", d.antegrade, d.retrograde, d.both);
    }
    let _ = writeln!(s, "{:<20} {:>32.2}", "fly-over 0° ∪ 90°", c.flyover_union_0_90);
    let _ = writeln!(
        s,
        "{} unseen patch(es) ≥ 300 mm² after both splits; methods agree within {:.2} pp",
        c.unseen_patches.len(),
        c.methods_agree_pp
    );
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use flyover_coverage::DirectionPercents;

    use super::*;

    #[test]
    fn timings_follow_pipeline_order_and_skip_stages_that_did_not_run() {
        let report = serde_json::json!({ "stages": {
            "camera": { "seconds": 0.5, "cached": true }, "segment": { "seconds": 1.25, "voxels": 3 },
            "mesh": { "seconds": 2.0 }, "coverage": { "flyover": {} } } });
        let rows = stage_timings(&report);
        let names: Vec<_> = rows.iter().map(|r| r.stage).collect();
        assert_eq!(names, ["segment", "mesh", "camera"], "coverage has no seconds here");
        assert_eq!(rows[0].seconds, 1.25);
        let table = timing_table(&rows, 4.0, Some(3 * 1024 * 1024));
        assert!(table.contains("segment              1.250\n"), "{table}");
        assert!(table.contains("camera               0.500  (from the cache)\n"), "{table}");
        assert!(table.contains("total                4.000\n"), "{table}");
        assert!(table.ends_with("peak memory (VmHWM): 3.0 MiB\n"), "{table}");
    }

    #[test]
    fn peak_memory_is_read_from_proc_status() {
        let status = "Name:\tflyover\nVmPeak:\t  999 kB\nVmHWM:\t    2048 kB\nVmRSS:\t 10 kB\n";
        assert_eq!(parse_vm_hwm(status), Some(2048 * 1024));
        assert_eq!(parse_vm_hwm("VmRSS: 10 kB\n"), None);
        assert_eq!(format_bytes(3 * 1024 * 1024 * 1024), "3.00 GiB");
        if cfg!(target_os = "linux") {
            assert!(peak_memory_bytes().unwrap() > 0);
        }
    }

    #[test]
    fn coverage_rows_hold_every_figure() {
        let row = |a, r, b| DirectionPercents { antegrade: a, retrograde: r, both: b };
        let c = CoverageReport {
            flyover: row(95.5, 95.5, 96.25),
            flythrough: row(70.0, 71.5, 88.0),
            flyover_union_0_90: 99.126,
            methods_agree_pp: 0.5,
            unseen_patches: Vec::new(),
            polyps: Vec::new(),
            seconds: 1.0,
        };
        let table = coverage_table(&c);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines[1], "fly-through              70.00       71.50     88.00");
        assert_eq!(lines[2], "fly-over                 95.50       95.50     96.25");
        assert!(lines[3].starts_with("fly-over 0° ∪ 90°") && lines[3].ends_with(" 99.13"), "{table}");
        assert!(lines[4].starts_with("0 unseen patch(es)") && lines[4].ends_with("0.50 pp"));
    }
}
