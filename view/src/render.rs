//! Pictures of a run: the arena at one tick — walls, obstacles, chargers, spots in their color
//! filled by occupancy, station ranges, radio links, robots colored by role and state with their
//! heading and the color they forage for, failed agents crossed out. One drawing function for
//! PNG, SVG and GIF (plotters); the web viewer draws the same picture with the same palette.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use chapar_core::geometry::Rect;
use chapar_core::scenario::{Color as SpotColor, Role};
use chapar_core::view::{AgentState, Scene, Snapshot};
use chapar_core::world::Status;

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Register the text font once (plotters draws text with ab_glyph from a TTF file).
pub fn font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or_else(|| format!("no DejaVu Sans font found ({}); install fonts-dejavu-core", FONT_PATHS[0]))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the font does not load".to_string())
    })
    .clone()
}

/// The palette, shared with the web viewer (`launch/viewer.html` uses the same hex values).
pub mod palette {
    use plotters::style::RGBColor;

    use chapar_core::scenario::Color;
    use chapar_core::world::Status;

    pub const BACKGROUND: RGBColor = RGBColor(0xff, 0xff, 0xff);
    pub const FLOOR: RGBColor = RGBColor(0xf2, 0xf2, 0xee);
    pub const WALL: RGBColor = RGBColor(0x37, 0x47, 0x4f);
    pub const OBSTACLE: RGBColor = RGBColor(0x90, 0xa4, 0xae);
    pub const CHARGER: RGBColor = RGBColor(0xff, 0xf5, 0x9d);
    pub const LINK: RGBColor = RGBColor(0x81, 0xd4, 0xfa);
    pub const STATION: RGBColor = RGBColor(0x0d, 0x47, 0xa1);
    pub const STATION_RANGE: RGBColor = RGBColor(0x64, 0xb5, 0xf6);
    pub const COURIER: RGBColor = RGBColor(0x6d, 0x4c, 0x41);
    pub const FAILED: RGBColor = RGBColor(0xbd, 0xbd, 0xbd);
    pub const HEADING: RGBColor = RGBColor(0xff, 0xff, 0xff);
    pub const TEXT: RGBColor = RGBColor(0x21, 0x21, 0x21);

    pub fn spot(c: Color) -> RGBColor {
        match c {
            Color::Green => RGBColor(0x2e, 0x7d, 0x32),
            Color::Black => RGBColor(0x21, 0x21, 0x21),
        }
    }

    /// A spot's unoccupied part: the same hue, light.
    pub fn spot_empty(c: Color) -> RGBColor {
        match c {
            Color::Green => RGBColor(0xc8, 0xe6, 0xc9),
            Color::Black => RGBColor(0xbd, 0xbd, 0xbd),
        }
    }

    pub fn status(s: Status) -> RGBColor {
        match s {
            Status::Foraging => RGBColor(0x1e, 0x88, 0xe5),
            Status::Travelling => RGBColor(0xfb, 0x8c, 0x00),
            Status::Working => RGBColor(0xe5, 0x39, 0x35),
            Status::Returning => RGBColor(0x8e, 0x24, 0xaa),
            Status::Charging => RGBColor(0xfd, 0xd8, 0x35),
            Status::Relaying => RGBColor(0x6d, 0x4c, 0x41),
            Status::Idle => RGBColor(0x61, 0x61, 0x61),
            Status::Surveying => RGBColor(0x00, 0xac, 0xc1),
        }
    }
}

/// Arena metres to image pixels (y up in the arena, down in the image).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub width: u32,
    pub height: u32,
    pub px_per_m: f64,
    arena: Rect,
    margin: f64,
    top: f64,
}

/// Room above the arena for the title line.
const TITLE_PX: f64 = 28.0;

impl Layout {
    /// A picture `width` pixels wide; the height follows the arena's aspect.
    pub fn new(arena: Rect, width: u32) -> Layout {
        let width = width.clamp(64, 8192);
        let margin = 12.0;
        let size = arena.max - arena.min;
        let px_per_m = (f64::from(width) - 2.0 * margin) / size.x.max(1e-6);
        let height = (size.y * px_per_m + 2.0 * margin + TITLE_PX).round().clamp(64.0, 8192.0) as u32;
        Layout { width, height, px_per_m, arena, margin, top: TITLE_PX }
    }

    /// The pixel of arena point (x, y).
    pub fn px(&self, x: f64, y: f64) -> (i32, i32) {
        let u = self.margin + (x - self.arena.min.x) * self.px_per_m;
        let v = self.top + self.margin + (self.arena.max.y - y) * self.px_per_m;
        (u.round() as i32, v.round() as i32)
    }

    fn len(&self, m: f64) -> i32 {
        (m * self.px_per_m).round() as i32
    }

    fn rect(&self, r: &Rect) -> [(i32, i32); 2] {
        [self.px(r.min.x, r.max.y), self.px(r.max.x, r.min.y)]
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{file}: {reason}")]
    File { file: String, reason: String },
    #[error("drawing failed: {0}")]
    Draw(String),
}

fn draw_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> RenderError {
    RenderError::Draw(e.to_string())
}

/// Draw `snap` of `scene` on `root` (which must be `layout`'s size).
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    layout: &Layout,
    scene: &Scene,
    snap: &Snapshot,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&palette::BACKGROUND)?;
    let arena = layout.rect(&scene.arena);
    root.draw(&Rectangle::new(arena, palette::FLOOR.filled()))?;
    // Station ranges first, cut to the arena by painting the margins over them.
    for (a, info) in snap.agents.iter().zip(&scene.agents) {
        if info.role == Role::Station && a.alive {
            root.draw(&Circle::new(
                layout.px(a.x, a.y),
                layout.len(info.radio_range_m),
                palette::STATION_RANGE.stroke_width(1),
            ))?;
        }
    }
    let (w, h) = (layout.width as i32, layout.height as i32);
    let [(x0, y0), (x1, y1)] = arena;
    for margin in [[(0, 0), (w, y0)], [(0, y1), (w, h)], [(0, y0), (x0, y1)], [(x1, y0), (w, y1)]] {
        root.draw(&Rectangle::new(margin, palette::BACKGROUND.filled()))?;
    }
    for c in &scene.chargers {
        root.draw(&Circle::new(
            layout.px(c.center[0], c.center[1]),
            layout.len(c.radius_m),
            palette::CHARGER.filled(),
        ))?;
    }
    for (i, s) in scene.spots.iter().enumerate() {
        let [tl, br] = layout.rect(&s.rect);
        root.draw(&Rectangle::new([tl, br], palette::spot_empty(s.color).filled()))?;
        // Filled from the bottom by the share of its capacity that works there now.
        let occupied = snap.occupancy.get(i).copied().unwrap_or(0);
        let share = (f64::from(occupied) / f64::from(s.capacity.max(1))).clamp(0.0, 1.0);
        if share > 0.0 {
            let top = br.1 - (f64::from(br.1 - tl.1) * share).round() as i32;
            root.draw(&Rectangle::new([(tl.0, top), br], palette::spot(s.color).filled()))?;
        }
        root.draw(&Rectangle::new([tl, br], palette::spot(s.color).stroke_width(2)))?;
    }
    for o in &scene.obstacles {
        root.draw(&Rectangle::new(layout.rect(o), palette::OBSTACLE.filled()))?;
    }
    root.draw(&Rectangle::new(arena, palette::WALL.stroke_width(3)))?;
    let pos = |a: &AgentState| layout.px(a.x, a.y);
    // The links, then the bodies on top.
    for &[from, to] in &snap.links {
        if let (Some(a), Some(b)) = (snap.agents.get(from as usize), snap.agents.get(to as usize)) {
            root.draw(&PathElement::new(vec![pos(a), pos(b)], palette::LINK.stroke_width(1)))?;
        }
    }
    let r = layout.len(scene.robot_radius_m).max(3);
    for a in &snap.agents {
        let p = pos(a);
        if a.role == Role::Station {
            let fill = if a.alive { palette::STATION } else { palette::FAILED };
            root.draw(&Rectangle::new([(p.0 - r, p.1 - r), (p.0 + r, p.1 + r)], fill.filled()))?;
        } else {
            let fill = match (a.alive, a.role) {
                (false, _) => palette::FAILED,
                (true, Role::Courier) => palette::COURIER,
                (true, _) => palette::status(a.status),
            };
            root.draw(&Circle::new(p, r, fill.filled()))?;
            if let Some(c) = a.color {
                root.draw(&Circle::new(p, r, palette::spot(c).stroke_width(2)))?;
            }
            let tip = (
                p.0 + (f64::from(r) * a.heading.cos()).round() as i32,
                p.1 - (f64::from(r) * a.heading.sin()).round() as i32,
            );
            root.draw(&PathElement::new(vec![p, tip], palette::HEADING.stroke_width(2)))?;
        }
        if !a.alive {
            let k = r + 2;
            let style = ShapeStyle::from(&palette::TEXT).stroke_width(2);
            root.draw(&PathElement::new(vec![(p.0 - k, p.1 - k), (p.0 + k, p.1 + k)], style))?;
            root.draw(&PathElement::new(vec![(p.0 - k, p.1 + k), (p.0 + k, p.1 - k)], style))?;
        }
    }
    if font().is_ok() {
        let working: u32 = snap.occupancy.iter().map(|&n| u32::from(n)).sum();
        let alive = snap.agents.iter().filter(|a| a.alive && a.role == Role::Worker).count();
        let title = format!(
            "{} · {} · tick {} (t = {:.1} s at its end) · {} working · {} workers up",
            scene.name,
            scene.method.name(),
            snap.tick,
            (snap.tick + 1) as f64 * scene.control_period_s,
            working,
            alive
        );
        root.draw(&Text::new(title, (12, 6), ("sans-serif", 16).into_font().color(&palette::TEXT)))?;
    }
    Ok(())
}

/// Render one frame to `path`: SVG if it ends in `.svg`, PNG otherwise.
pub fn frame(path: &Path, scene: &Scene, snap: &Snapshot, width: u32) -> Result<Layout, RenderError> {
    let layout = Layout::new(scene.arena, width);
    let size = (layout.width, layout.height);
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(&root, &layout, scene, snap).map_err(draw_err)?;
        root.present().map_err(|e| file_err(path, e))?;
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw(&root, &layout, scene, snap).map_err(draw_err)?;
        root.present().map_err(|e| file_err(path, e))?;
    }
    Ok(layout)
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::File { file: path.display().to_string(), reason: e.to_string() }
}

/// An animated GIF of `snaps`, `delay_ms` per frame.
pub fn gif<'a>(
    path: &Path,
    scene: &Scene,
    snaps: impl IntoIterator<Item = &'a Snapshot>,
    width: u32,
    delay_ms: u32,
) -> Result<usize, RenderError> {
    let layout = Layout::new(scene.arena, width);
    let root = BitMapBackend::gif(path, (layout.width, layout.height), delay_ms)
        .map_err(|e| file_err(path, e))?
        .into_drawing_area();
    let mut n = 0;
    for snap in snaps {
        draw(&root, &layout, scene, snap).map_err(draw_err)?;
        root.present().map_err(|e| file_err(path, e))?;
        n += 1;
    }
    Ok(n)
}

/// What the legend shows, in order (the web viewer's legend lists the same).
pub fn legend() -> Vec<(&'static str, RGBColor)> {
    let mut v: Vec<(&'static str, RGBColor)> = [
        Status::Foraging,
        Status::Surveying,
        Status::Travelling,
        Status::Working,
        Status::Returning,
        Status::Charging,
        Status::Idle,
    ]
    .into_iter()
    .map(|s| (status_name(s), palette::status(s)))
    .collect();
    v.extend([
        ("courier", palette::COURIER),
        ("station", palette::STATION),
        ("failed", palette::FAILED),
        ("green spot", palette::spot(SpotColor::Green)),
        ("black spot", palette::spot(SpotColor::Black)),
    ]);
    v
}

pub fn status_name(s: Status) -> &'static str {
    match s {
        Status::Foraging => "foraging",
        Status::Travelling => "travelling",
        Status::Working => "working",
        Status::Returning => "returning",
        Status::Charging => "charging",
        Status::Relaying => "relaying",
        Status::Idle => "idle",
        Status::Surveying => "surveying",
    }
}

#[cfg(test)]
mod tests {
    use chapar_core::geometry::Vec2;
    use chapar_core::scenario::Method;
    use chapar_core::view::{SceneAgent, SceneSpot};

    use super::*;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
        Rect { min: Vec2::new(x0, y0), max: Vec2::new(x1, y1) }
    }

    fn agent(role: Role, id: u16, x: f64, y: f64, status: Status, alive: bool) -> AgentState {
        AgentState {
            role,
            id,
            x,
            y,
            heading: std::f64::consts::FRAC_PI_2,
            status,
            color: None,
            energy_ticks: None,
            alive,
        }
    }

    #[test]
    fn pixels_show_spots_and_robots_where_they_are() {
        let scene = Scene {
            name: "t".into(),
            method: Method::STATIC,
            seed: 1,
            run_ticks: 10,
            control_period_s: 0.1,
            arena: rect(0.0, 0.0, 2.0, 1.0),
            robot_radius_m: 0.05,
            obstacles: vec![rect(0.9, 0.0, 1.1, 0.2)],
            spots: vec![
                SceneSpot { id: 0, rect: rect(0.1, 0.6, 0.4, 0.9), color: SpotColor::Green, capacity: 2 },
                SceneSpot { id: 1, rect: rect(0.1, 0.1, 0.4, 0.4), color: SpotColor::Black, capacity: 2 },
            ],
            chargers: vec![],
            agents: vec![
                SceneAgent { role: Role::Worker, id: 1, radio_range_m: 0.5 },
                SceneAgent { role: Role::Worker, id: 2, radio_range_m: 0.5 },
                SceneAgent { role: Role::Courier, id: 1, radio_range_m: 0.5 },
            ],
        };
        let snap = Snapshot {
            tick: 3,
            agents: vec![
                agent(Role::Worker, 1, 1.5, 0.5, Status::Foraging, true),
                agent(Role::Worker, 2, 1.7, 0.8, Status::Working, false),
                agent(Role::Courier, 1, 0.7, 0.5, Status::Relaying, true),
            ],
            occupancy: vec![2, 0],
            links: vec![],
            faults: vec![],
        };
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("f.png");
        let layout = frame(&path, &scene, &snap, 400).expect("renders");
        let img = image::open(&path).expect("a PNG").to_rgb8();
        assert_eq!((img.width(), img.height()), (layout.width, layout.height));
        assert_eq!(layout.width, 400);
        let at = |x: f64, y: f64, dy: i32| {
            let (u, v) = layout.px(x, y);
            let p = img.get_pixel(u as u32, (v + dy) as u32);
            RGBColor(p[0], p[1], p[2])
        };
        // The heading points up (+y), so the pixel just below a robot's centre is its body.
        assert_eq!(at(1.5, 0.5, 4), palette::status(Status::Foraging), "a foraging worker");
        assert_eq!(at(0.7, 0.5, 4), palette::COURIER, "a courier");
        assert_eq!(at(1.7, 0.8, 0), palette::TEXT, "a failed robot is crossed out");
        assert_eq!(at(1.7 + 0.03, 0.8, 0), palette::FAILED, "and grey");
        assert_eq!(at(0.25, 0.75, 0), palette::spot(SpotColor::Green), "a full spot is filled");
        assert_eq!(at(0.25, 0.25, 0), palette::spot_empty(SpotColor::Black), "an empty spot is not");
        assert_eq!(at(1.0, 0.1, 0), palette::OBSTACLE);
        assert_eq!(at(1.3, 0.3, 0), palette::FLOOR);
        // SVG from the same drawing.
        let svg = dir.path().join("f.svg");
        frame(&svg, &scene, &snap, 400).expect("renders SVG");
        let text = std::fs::read_to_string(&svg).expect("SVG text");
        assert!(text.starts_with("<svg") && text.contains("#1E88E5"), "the foraging color is in the SVG");
    }

    #[test]
    fn a_half_full_spot_is_filled_from_the_bottom() {
        let layout = Layout::new(rect(0.0, 0.0, 1.0, 1.0), 200);
        let scene = Scene {
            name: "t".into(),
            method: Method::STATIC,
            seed: 1,
            run_ticks: 1,
            control_period_s: 0.1,
            arena: rect(0.0, 0.0, 1.0, 1.0),
            robot_radius_m: 0.05,
            obstacles: vec![],
            spots: vec![SceneSpot { id: 0, rect: rect(0.2, 0.2, 0.8, 0.8), color: SpotColor::Green, capacity: 2 }],
            chargers: vec![],
            agents: vec![],
        };
        let snap = Snapshot { occupancy: vec![1], ..Snapshot::default() };
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("h.png");
        frame(&path, &scene, &snap, 200).expect("renders");
        let img = image::open(&path).expect("a PNG").to_rgb8();
        let at = |x: f64, y: f64| {
            let (u, v) = layout.px(x, y);
            let p = img.get_pixel(u as u32, v as u32);
            RGBColor(p[0], p[1], p[2])
        };
        assert_eq!(at(0.5, 0.3), palette::spot(SpotColor::Green));
        assert_eq!(at(0.5, 0.7), palette::spot_empty(SpotColor::Green));
    }
}
