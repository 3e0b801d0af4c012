//! `chapar render`: pictures of a recording — one tick as PNG or SVG, or an animation as a GIF
//! or a folder of PNG frames.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::Args;

use chapar_view::Recording;
use chapar_view::render;

use crate::Failure;

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// A recording (`chapar run ... --record run.mcap`).
    pub recording: PathBuf,
    /// The tick to draw (default: the last one recorded).
    #[arg(long)]
    pub tick: Option<u64>,
    /// The picture of --tick: SVG if the name ends in .svg, PNG otherwise.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// An animated GIF of the ticks --from..=--to, every --every.
    #[arg(long, value_name = "FILE")]
    pub gif: Option<PathBuf>,
    /// A folder of PNG frames (tick-000123.png) of the same ticks.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// First tick of an animation (default: the recording's first).
    #[arg(long)]
    pub from: Option<u64>,
    /// Last tick of an animation, included (default: the recording's last).
    #[arg(long)]
    pub to: Option<u64>,
    /// Draw every k-th tick of an animation.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Milliseconds per GIF frame.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u32).range(10..=10_000))]
    pub delay_ms: u32,
    /// Picture width in pixels (the height follows the arena).
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(64..=8192))]
    pub width: u32,
}

pub fn run(args: &RenderArgs) -> Result<(), Failure> {
    if args.out.is_none() && args.gif.is_none() && args.frames.is_none() {
        return Err(Failure::Input(anyhow!("say what to draw: --out FILE, --gif FILE or --frames DIR")));
    }
    if args.tick.is_some() && args.out.is_none() {
        return Err(Failure::Input(anyhow!("--tick picks the tick of --out; animations take --from and --to")));
    }
    let rec = Recording::read(&args.recording).map_err(|e| Failure::Input(e.into()))?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "warning: {} ends early ({why}); drawing the {} ticks before that",
            args.recording.display(),
            rec.ticks.len()
        );
    }
    let (Some(first), Some(last)) = (rec.ticks.first(), rec.ticks.last()) else {
        return Err(Failure::Input(anyhow!("{}: the recording holds no tick", args.recording.display())));
    };
    let range =
        |t: u64| anyhow!("{}: no tick {t} (recorded: {}..={})", args.recording.display(), first.tick, last.tick);
    let draw_err = |e: render::RenderError| match e {
        render::RenderError::File { .. } => Failure::Input(e.into()),
        render::RenderError::Draw(_) => Failure::Runtime(e.into()),
    };
    if let Some(out) = &args.out {
        let tick = args.tick.unwrap_or(last.tick);
        let snap = rec.at(tick).ok_or_else(|| Failure::Input(range(tick)))?;
        let layout = render::frame(out, &rec.scene, snap, args.width).map_err(draw_err)?;
        println!("{}: tick {tick}, {}x{} px", out.display(), layout.width, layout.height);
    }
    let from = args.from.unwrap_or(first.tick);
    let to = args.to.unwrap_or(last.tick);
    if from > to {
        return Err(Failure::Input(anyhow!("--from {from} is after --to {to}")));
    }
    let picked: Vec<_> = rec
        .ticks
        .iter()
        .filter(|t| t.tick >= from && t.tick <= to && (t.tick - from).is_multiple_of(args.every))
        .collect();
    if (args.gif.is_some() || args.frames.is_some()) && picked.is_empty() {
        return Err(Failure::Input(range(from)));
    }
    if let Some(gif) = &args.gif {
        let n = render::gif(gif, &rec.scene, picked.iter().copied(), args.width, args.delay_ms).map_err(draw_err)?;
        println!("{}: {n} frames, ticks {from}..={to} every {}", gif.display(), args.every);
    }
    if let Some(dir) = &args.frames {
        std::fs::create_dir_all(dir).map_err(|e| Failure::Input(anyhow!("--frames {}: {e}", dir.display())))?;
        for snap in &picked {
            render::frame(&dir.join(format!("tick-{:06}.png", snap.tick)), &rec.scene, snap, args.width)
                .map_err(draw_err)?;
        }
        println!("{}: {} frames", dir.display(), picked.len());
    }
    Ok(())
}
