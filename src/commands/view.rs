//! `facefuse view` and `facefuse demo`: the desktop viewer, and its frame-time report on exit.

use anyhow::Result;
use facefuse::viewer;

pub fn run(args: &viewer::ViewOptions, mode: viewer::Mode) -> Result<()> {
    let report = viewer::run(args, mode)?;
    if let Some((mean, p95, n)) = report.frame_time {
        println!("frame time: mean {mean:.2} ms, p95 {p95:.2} ms over {n} frames");
        let c = report.controls;
        println!(
            "side panel: shown from its cache {} times, rendered into it {} times",
            c.shown, c.rendered
        );
    }
    Ok(())
}
