//! Our primary-ray throughput beside Embree's on the same mesh and the same rays.
//!
//! `cargo run --release -p flyover-render --example embree_compare -- [OUT_DIR] [VIEWS] [SIZE]` writes
//! `OUT_DIR/colon.obj` (the clinical phantom's surface) and `OUT_DIR/cameras.json` (VIEWS fly-through
//! cameras along its true centerline, SIZE × SIZE pixels; defaults `out`, 16, 512), then prints one JSON
//! line per thread count with our rays per second (best of 5, by wall clock and by CPU time). The peer on the same files:
//! `$(../shared/peers/setup) ../shared/peers/peers.py rays --mesh out/colon.obj --cameras out/cameras.json
//! --width 512 --height 512`.

use std::path::PathBuf;
use std::time::Instant;

use flyover_mesh::write_obj;
use flyover_render::{IdBuffer, NO_HIT, Scene, View, cast_views, write_views_json};

/// Casts per thread count; the fastest is reported, as `peers.py` keeps the best of `--repeat`.
const REPEAT: usize = 5;

#[path = "../benches/support/mod.rs"]
mod support;

// The report is this example's output.
#[allow(clippy::print_stdout)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().map_or("out", String::as_str));
    let count: usize = args.get(1).map_or(Ok(16), |s| s.parse())?;
    let size: u32 = args.get(2).map_or(Ok(512), |s| s.parse())?;
    std::fs::create_dir_all(&out)?;

    let (truth, mesh) = support::clinical_mesh();
    let views = support::centerline_views(&truth, count, size, size);
    write_obj(&mesh, &out.join("colon.obj"))?;
    write_views_json(&out.join("cameras.json"), &views)?;

    let start = Instant::now();
    let scene = Scene::new(&mesh)?;
    let build_seconds = start.elapsed().as_secs_f64();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        let runs: Vec<_> = (0..REPEAT)
            .map(|_| {
                let cpu = process_cpu_seconds();
                let (buffers, stats) = pool.install(|| cast_views(&scene, &views));
                (buffers, stats, cpu.zip(process_cpu_seconds()).map(|(a, b)| b - a))
            })
            .collect();
        let best_cpu = runs.iter().filter_map(|r| r.2).fold(f64::INFINITY, f64::min);
        let (buffers, best, _) = runs
            .into_iter()
            .min_by(|a, b| a.1.seconds.total_cmp(&b.1.seconds))
            .expect("REPEAT > 0 runs were made");
        let line = serde_json::json!({
            "peer": "flyover-render", "stage": "rays", "threads": threads, "seconds": best.seconds,
            "build_seconds": build_seconds, "rays": best.rays, "mrays_per_s": best.rays_per_second / 1e6,
            "cpu_seconds": best_cpu, "mrays_per_cpu_s": best.rays as f64 / best_cpu / 1e6,
            "hits": hits(&buffers), "triangles": mesh.triangle_count(), "views": views.len(),
            "single_ray_disagreements": disagreements(&scene, &views, &buffers),
        });
        println!("{line}");
    }
    Ok(())
}

/// CPU time of this process so far (all threads, user + system), from `/proc/self/stat` on Linux at its
/// usual 100 ticks a second: on a shared machine wall time also counts the waits for a core, CPU time not.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces: utime and stime are the
    // 12th and 13th of them.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Pixels (every 7th) where the packet answer differs from [`Scene::first_hit`] on the same ray.
fn disagreements(scene: &Scene<'_>, views: &[View], buffers: &[IdBuffer]) -> usize {
    let mut differ = 0;
    for (view, ids) in views.iter().zip(buffers) {
        for i in (0..view.pixel_count()).step_by(7) {
            let (x, y) = ((i % view.width() as usize) as u32, (i / view.width() as usize) as u32);
            let single = scene.first_hit(view.position(), view.ray_direction(x, y));
            differ += usize::from(single != ids.hit(x, y));
        }
    }
    differ
}

fn hits(buffers: &[IdBuffer]) -> usize {
    buffers.iter().map(|b| b.triangles().iter().filter(|&&t| t != NO_HIT).count()).sum()
}
