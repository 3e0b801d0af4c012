//! Shapes, ray casts and a uniform grid for neighbour queries.
//!
//! Everything is 2-D (the arena floor); `Vec2` is nalgebra's. Rectangles are axis-aligned, which
//! is what the paper's arena, spots and our obstacles are.

use serde::{Deserialize, Serialize};

pub type Vec2 = nalgebra::Vector2<f64>;

/// An axis-aligned rectangle, `min` ≤ `max` component-wise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    pub min: Vec2,
    pub max: Vec2,
}

impl Rect {
    pub fn from_center(center: Vec2, size: Vec2) -> Self {
        Self { min: center - size / 2.0, max: center + size / 2.0 }
    }

    pub fn center(&self) -> Vec2 {
        (self.min + self.max) / 2.0
    }

    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }

    pub fn area(&self) -> f64 {
        let s = self.size();
        s.x * s.y
    }

    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// True when the interiors intersect (touching edges do not count).
    pub fn overlaps(&self, other: &Rect) -> bool {
        self.min.x < other.max.x && other.min.x < self.max.x && self.min.y < other.max.y && other.min.y < self.max.y
    }

    /// True when `other` lies entirely inside `self`.
    pub fn encloses(&self, other: &Rect) -> bool {
        other.min.x >= self.min.x && other.min.y >= self.min.y && other.max.x <= self.max.x && other.max.y <= self.max.y
    }

    /// The point of the rectangle nearest to `p`.
    pub fn closest_point(&self, p: Vec2) -> Vec2 {
        Vec2::new(p.x.clamp(self.min.x, self.max.x), p.y.clamp(self.min.y, self.max.y))
    }

    /// Does a disc of `radius` at `c` overlap the rectangle?
    pub fn overlaps_disc(&self, c: Vec2, radius: f64) -> bool {
        (self.closest_point(c) - c).norm_squared() < radius * radius
    }

    /// Distance along the ray `origin + t·dir` (`dir` a unit vector) to the rectangle's boundary,
    /// for a ray that starts outside it; `None` when it misses. Slab method.
    pub fn ray_hit(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        let mut t_min = 0.0_f64;
        let mut t_max = f64::INFINITY;
        for axis in 0..2 {
            let (o, d, lo, hi) = (origin[axis], dir[axis], self.min[axis], self.max[axis]);
            if d.abs() < 1e-12 {
                if o < lo || o > hi {
                    return None;
                }
            } else {
                let (mut t0, mut t1) = ((lo - o) / d, (hi - o) / d);
                if t0 > t1 {
                    std::mem::swap(&mut t0, &mut t1);
                }
                t_min = t_min.max(t0);
                t_max = t_max.min(t1);
                if t_min > t_max {
                    return None;
                }
            }
        }
        Some(t_min)
    }

    /// Does the segment `a`-`b` pass through the rectangle's interior?
    pub fn blocks_segment(&self, a: Vec2, b: Vec2) -> bool {
        let d = b - a;
        let len = d.norm();
        if len < 1e-12 {
            return self.contains(a);
        }
        let strict = Rect { min: self.min + Vec2::repeat(1e-9), max: self.max - Vec2::repeat(1e-9) };
        if strict.contains(a) || strict.contains(b) {
            return true;
        }
        matches!(strict.ray_hit(a, d / len), Some(t) if t <= len)
    }
}

/// Distance along the ray `origin + t·dir` (unit `dir`) to a circle, from outside it.
pub fn ray_circle(origin: Vec2, dir: Vec2, center: Vec2, radius: f64) -> Option<f64> {
    let m = origin - center;
    let b = m.dot(&dir);
    let c = m.norm_squared() - radius * radius;
    if c > 0.0 && b > 0.0 {
        return None;
    }
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    Some((-b - disc.sqrt()).max(0.0))
}

/// Distance along a ray from a point inside `bounds` to the bounds' edge.
pub fn ray_exit(bounds: &Rect, origin: Vec2, dir: Vec2) -> f64 {
    let mut t = f64::INFINITY;
    for axis in 0..2 {
        let d = dir[axis];
        if d > 1e-12 {
            t = t.min((bounds.max[axis] - origin[axis]) / d);
        } else if d < -1e-12 {
            t = t.min((bounds.min[axis] - origin[axis]) / d);
        }
    }
    t.max(0.0)
}

/// Wrap an angle into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    // Already there (nearly always: a heading after one sub-step's turn): `a % TAU` would be
    // `a` itself, exactly, and the rest leaves it; the remainder is a call into compiler-builtins'
    // `fmod` (3 % of an in-process tick's instructions at a thousand workers).
    if a > -PI && a <= PI {
        return a;
    }
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// A fixed list of rectangles (the spots), indexed by where they are: which is the first of
/// them, in list order, that contains a point — the answer of a search of the whole list — is
/// looked for among the rectangles that meet the point's cell only.
///
/// Every robot's ground sensor and the world's reading of every action ask it, every tick:
/// searching all 600 spots of the thousand-worker arena was a fifth of an in-process tick's
/// instructions (`valgrind --tool=callgrind`).
///
/// Why the cell's list is enough: the cell of a coordinate is the floor of `(v - origin) /
/// cell_m`, and subtracting the same number and dividing by the same positive number are
/// monotone in floating point, as is the floor; so for a point `p` in a rectangle (`min ≤ p ≤
/// max` on each axis) the cell of `p` lies between the cells of `min` and `max`, and the
/// rectangle is filed in every cell of that range (clamped to the grid, which a cell of the
/// grid's is within). A point outside the grid, or not a number, is searched through the whole
/// list. Each cell lists its rectangles in list order, so the first of them that contains the
/// point is the first of the list that does.
#[derive(Debug, Clone)]
pub struct RectIndex {
    rects: Vec<Rect>,
    origin: Vec2,
    cell_m: f64,
    cols: usize,
    rows: usize,
    /// The rectangles of cell `c` are `items[starts[c]..starts[c + 1]]`, ascending.
    starts: Vec<u32>,
    items: Vec<u32>,
}

/// Cells of a [`RectIndex`] along its longer side.
const RECT_INDEX_CELLS: usize = 64;

impl RectIndex {
    /// Index `rects` over the cells of `bounds` (square cells, [`RECT_INDEX_CELLS`] along the
    /// longer side).
    pub fn new(bounds: Rect, rects: impl IntoIterator<Item = Rect>) -> Self {
        let rects: Vec<Rect> = rects.into_iter().collect();
        let size = bounds.size();
        let side = size.x.max(size.y);
        let cell_m = if side.is_finite() && side > 0.0 { side / RECT_INDEX_CELLS as f64 } else { 1.0 };
        let count = |len: f64| ((len / cell_m).ceil() as usize).clamp(1, RECT_INDEX_CELLS);
        let (cols, rows) = (count(size.x), count(size.y));
        let mut index = RectIndex {
            rects: Vec::new(),
            origin: bounds.min,
            cell_m,
            cols,
            rows,
            starts: Vec::new(),
            items: Vec::new(),
        };
        // The cells each rectangle is filed in, counted, then written cell by cell in list order.
        let spans: Vec<[usize; 4]> = rects.iter().map(|r| index.span(r)).collect();
        let mut starts = vec![0u32; cols * rows + 1];
        for &[x0, x1, y0, y1] in &spans {
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    starts[cy * cols + cx + 1] += 1;
                }
            }
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut cursor = starts.clone();
        let mut items = vec![0u32; starts[cols * rows] as usize];
        for (i, &[x0, x1, y0, y1]) in spans.iter().enumerate() {
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    let slot = &mut cursor[cy * cols + cx];
                    items[*slot as usize] = i as u32;
                    *slot += 1;
                }
            }
        }
        (index.rects, index.starts, index.items) = (rects, starts, items);
        index
    }

    /// Where `v` falls along an axis, in cells from `origin` (the cell is its floor).
    fn raw_cell(&self, v: f64, origin: f64) -> f64 {
        (v - origin) / self.cell_m
    }

    /// The cell of `q` (a [`RectIndex::raw_cell`]) if within `0..n`.
    fn cell_within(q: f64, n: usize) -> Option<usize> {
        // `q as usize` truncates, the floor for q ≥ 0 (and saturates far out).
        (q >= 0.0).then_some(q as usize).filter(|&c| c < n)
    }

    /// The cell of `q`, clamped to `0..n` (NaN to 0).
    fn cell_clamped(q: f64, n: usize) -> usize {
        (q as usize).min(n - 1)
    }

    /// The cells a rectangle is filed in: columns `x0..=x1`, rows `y0..=y1`.
    ///
    /// A rectangle that is not a number contains nothing: wherever it is filed (NaN's cell is
    /// 0), a search passes over it; one with min > max on an axis has an empty range of cells.
    fn span(&self, r: &Rect) -> [usize; 4] {
        let (qx0, qx1) = (self.raw_cell(r.min.x, self.origin.x), self.raw_cell(r.max.x, self.origin.x));
        let (qy0, qy1) = (self.raw_cell(r.min.y, self.origin.y), self.raw_cell(r.max.y, self.origin.y));
        let [x0, x1] = [qx0, qx1].map(|q| Self::cell_clamped(q, self.cols));
        let [y0, y1] = [qy0, qy1].map(|q| Self::cell_clamped(q, self.rows));
        [x0, x1, y0, y1]
    }

    /// The rectangles of `p`'s cell, or none if `p` is outside the grid (or not a number).
    fn cell_items(&self, p: Vec2) -> Option<&[u32]> {
        let cx = Self::cell_within(self.raw_cell(p.x, self.origin.x), self.cols)?;
        let cy = Self::cell_within(self.raw_cell(p.y, self.origin.y), self.rows)?;
        let c = cy * self.cols + cx;
        Some(&self.items[self.starts[c] as usize..self.starts[c + 1] as usize])
    }

    /// The index of the first rectangle that contains `p`.
    pub fn first_containing(&self, p: Vec2) -> Option<usize> {
        match self.cell_items(p) {
            Some(items) => items.iter().map(|&i| i as usize).find(|&i| self.rects[i].contains(p)),
            None => self.rects.iter().position(|r| r.contains(p)),
        }
    }

    /// How many rectangles a search at `p` looks at (`None`: all of them).
    #[cfg(test)]
    fn candidates(&self, p: Vec2) -> Option<usize> {
        self.cell_items(p).map(<[u32]>::len)
    }
}

/// A uniform grid over a rectangle, holding item indices per cell. Rebuilt whole each time;
/// its buffers are kept between rebuilds so steady-state use does not allocate.
#[derive(Debug, Clone)]
pub struct Grid {
    origin: Vec2,
    cell_m: f64,
    widest_cell_m: f64,
    cols: usize,
    rows: usize,
    /// Items of cell `c` are `items[starts[c]..starts[c + 1]]` (a counting sort: two passes,
    /// no per-cell vectors, no allocation once the buffers have grown to the item count).
    starts: Vec<u32>,
    items: Vec<u32>,
    keyed: Vec<(u32, u32)>,
    cursor: Vec<u32>,
}

impl Grid {
    pub fn new(bounds: Rect, cell_m: f64) -> Self {
        let cell_m = cell_m.max(1e-3);
        let size = bounds.size();
        let cols = ((size.x / cell_m).ceil() as usize).clamp(1, 4096);
        let rows = ((size.y / cell_m).ceil() as usize).clamp(1, 4096);
        let last = |len: f64, n: usize| len - (n - 1) as f64 * cell_m;
        Self {
            origin: bounds.min,
            cell_m,
            widest_cell_m: cell_m.max(last(size.x, cols)).max(last(size.y, rows)),
            cols,
            rows,
            starts: vec![0; cols * rows + 1],
            items: Vec::new(),
            keyed: Vec::new(),
            cursor: vec![0; cols * rows + 1],
        }
    }

    /// The widest a cell is over the bounds, along either axis: the side asked for, or more in
    /// the last column or row when the grid would have had more than 4,096 a side (the border
    /// cells take what lies beyond them).
    pub fn widest_cell_m(&self) -> f64 {
        self.widest_cell_m
    }

    /// The cell of `p`, the border cells taking what lies beyond them. A cast to `usize`
    /// truncates towards zero and saturates (negatives and NaN to 0), which for a cell index is
    /// the floor clamped at 0, without `f64::floor` (a call into libm on the baseline x86-64
    /// target, 4 % of an in-process tick at ten workers).
    fn cell_of(&self, p: Vec2) -> (usize, usize) {
        let rel = (p - self.origin) / self.cell_m;
        let cx = (rel.x as usize).min(self.cols - 1);
        let cy = (rel.y as usize).min(self.rows - 1);
        (cx, cy)
    }

    /// Replace the contents with `items` (id, position). Within a cell, items keep their order.
    pub fn rebuild(&mut self, items: impl Iterator<Item = (u32, Vec2)>) {
        self.keyed.clear();
        self.starts.iter_mut().for_each(|s| *s = 0);
        for (item, p) in items {
            let (cx, cy) = self.cell_of(p);
            let c = cy * self.cols + cx;
            self.keyed.push((c as u32, item));
            self.starts[c + 1] += 1;
        }
        for c in 1..self.starts.len() {
            self.starts[c] += self.starts[c - 1];
        }
        self.cursor.copy_from_slice(&self.starts);
        self.items.clear();
        self.items.resize(self.keyed.len(), 0);
        for &(c, item) in &self.keyed {
            let slot = &mut self.cursor[c as usize];
            self.items[*slot as usize] = item;
            *slot += 1;
        }
    }

    /// Calls `f` for every item whose cell touches the square of half-side `radius` around `p`.
    /// Candidates only: the caller checks the exact distance. Items come cell by cell, so a
    /// caller that needs an order sorts them.
    pub fn for_each_near(&self, p: Vec2, radius: f64, mut f: impl FnMut(u32)) {
        let radius = radius.max(0.0);
        let (x0, y0) = self.cell_of(p - Vec2::repeat(radius));
        let (x1, y1) = self.cell_of(p + Vec2::repeat(radius));
        if x0 > x1 || y0 > y1 {
            return; // not a number
        }
        for cy in y0..=y1 {
            let row = cy * self.cols;
            let (a, b) = (self.starts[row + x0] as usize, self.starts[row + x1 + 1] as usize);
            for &item in &self.items[a..b] {
                f(item);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_rect_and_circle() {
        let r = Rect::from_center(Vec2::new(2.0, 0.0), Vec2::new(1.0, 1.0));
        let t = r.ray_hit(Vec2::zeros(), Vec2::x()).expect("hit");
        assert!((t - 1.5).abs() < 1e-12);
        assert!(r.ray_hit(Vec2::zeros(), Vec2::y()).is_none());
        let t = ray_circle(Vec2::zeros(), Vec2::x(), Vec2::new(1.0, 0.0), 0.25).expect("hit");
        assert!((t - 0.75).abs() < 1e-12);
        assert!(ray_circle(Vec2::zeros(), -Vec2::x(), Vec2::new(1.0, 0.0), 0.25).is_none());
    }

    #[test]
    fn segment_blocking() {
        let r = Rect::from_center(Vec2::new(1.0, 1.0), Vec2::new(0.5, 0.5));
        assert!(r.blocks_segment(Vec2::new(0.0, 1.0), Vec2::new(2.0, 1.0)));
        assert!(!r.blocks_segment(Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)));
        assert!(!r.blocks_segment(Vec2::new(0.0, 0.0), Vec2::new(0.5, 0.5)));
    }

    #[test]
    fn rect_centre_and_overlap_at_the_boundary() {
        let r = Rect { min: Vec2::new(1.0, 2.0), max: Vec2::new(3.0, 6.0) };
        assert_eq!(r.center(), Vec2::new(2.0, 4.0));
        assert_eq!((r.size(), r.area()), (Vec2::new(2.0, 4.0), 8.0));
        // Touching along an edge or at a corner is not overlapping (spots may touch).
        let right = Rect { min: Vec2::new(3.0, 2.0), max: Vec2::new(4.0, 6.0) };
        let above = Rect { min: Vec2::new(1.0, 6.0), max: Vec2::new(3.0, 7.0) };
        let corner = Rect { min: Vec2::new(3.0, 6.0), max: Vec2::new(4.0, 7.0) };
        for other in [right, above, corner] {
            assert!(!r.overlaps(&other) && !other.overlaps(&r), "{other:?}");
        }
        let into = Rect { min: Vec2::new(2.9, 5.9), max: Vec2::new(4.0, 7.0) };
        assert!(r.overlaps(&into) && into.overlaps(&r));
        // A disc touching the rectangle is clear of it (start cells exactly `clearance` away
        // are allowed); a hair closer overlaps.
        assert!(!r.overlaps_disc(Vec2::new(3.5, 4.0), 0.5));
        assert!(!r.overlaps_disc(Vec2::new(2.0, 1.75), 0.25));
        assert!(r.overlaps_disc(Vec2::new(3.5, 4.0), 0.5 + 1e-9));
    }

    #[test]
    fn rays_at_the_boundary() {
        let r = Rect { min: Vec2::new(1.0, 1.0), max: Vec2::new(2.0, 2.0) };
        // A ray running exactly along an edge touches it (the sensors see a wall they slide along).
        assert_eq!(r.ray_hit(Vec2::new(0.0, 2.0), Vec2::x()), Some(1.0));
        assert_eq!(r.ray_hit(Vec2::new(0.0, 1.0), Vec2::x()), Some(1.0));
        assert_eq!(r.ray_hit(Vec2::new(0.0, 2.0 + 1e-9), Vec2::x()), None);
        // From a point on a circle, outwards: it touches at once; a ray that passes beside a
        // circle (approaching it first) misses.
        let c = Vec2::new(1.0, 0.0);
        assert_eq!(ray_circle(Vec2::new(1.25, 0.0), Vec2::x(), c, 0.25), Some(0.0));
        assert_eq!(ray_circle(Vec2::new(0.0, 1.0), Vec2::x(), c, 0.25), None, "passes above it");
        assert_eq!(ray_circle(Vec2::new(0.0, 0.25), Vec2::x(), c, 0.25), Some(1.0), "grazes its top");
    }

    #[test]
    fn wrap_brings_every_angle_into_the_half_open_interval() {
        use std::f64::consts::{PI, TAU};
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(wrap_angle(4.0), 4.0 - TAU));
        assert!(close(wrap_angle(-4.0), -4.0 + TAU));
        assert!(close(wrap_angle(7.0), 7.0 - TAU));
        assert!(close(wrap_angle(-7.0), -7.0 + TAU));
        assert!(close(wrap_angle(PI), PI), "π stays");
        assert!(close(wrap_angle(-PI), PI), "-π becomes π");
        assert!(close(wrap_angle(1.0), 1.0));
    }

    #[test]
    fn a_grid_away_from_the_origin_finds_its_items() {
        let bounds = Rect { min: Vec2::new(10.0, 20.0), max: Vec2::new(14.0, 24.0) };
        let mut g = Grid::new(bounds, 1.0);
        g.rebuild([(0, Vec2::new(10.5, 20.5)), (1, Vec2::new(13.5, 23.5)), (2, Vec2::new(12.1, 22.1))].into_iter());
        let near = |p: Vec2, r: f64| {
            let mut out = Vec::new();
            g.for_each_near(p, r, |i| out.push(i));
            out.sort_unstable();
            out
        };
        assert_eq!(near(Vec2::new(10.4, 20.6), 0.2), vec![0]);
        assert_eq!(near(Vec2::new(13.6, 23.4), 0.2), vec![1]);
        assert_eq!(near(Vec2::new(12.0, 22.0), 0.3), vec![2]);
    }

    #[test]
    fn a_cell_is_the_floor_of_the_offset_clamped_to_the_grid() {
        let bounds = Rect { min: Vec2::new(-1.0, 2.0), max: Vec2::new(2.0, 4.0) };
        let g = Grid::new(bounds, 0.5);
        let reference = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 1);
        let values = [-1e300, -3.0, -1.0, -0.75, -0.5, -0.25, -1e-9, -0.0, 0.0, 1e-9, 0.25, 0.5, 0.75, 1.0, 1.5, 1.999]
            .into_iter()
            .chain([2.0, 2.5, 3.0, 3.75, 4.0, 4.25, 1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
        for x in values.clone() {
            for y in values.clone() {
                let rel = (Vec2::new(x, y) - bounds.min) / 0.5;
                assert_eq!(g.cell_of(Vec2::new(x, y)), (reference(rel.x, 6), reference(rel.y, 4)), "({x}, {y})");
            }
        }
    }

    #[test]
    fn segment_blocking_edge_cases() {
        // The square [0.75, 1.25]^2.
        let r = Rect::from_center(Vec2::new(1.0, 1.0), Vec2::new(0.5, 0.5));
        let v = Vec2::new;
        // Along an edge, or grazing a corner: touching the boundary is not passing through.
        assert!(!r.blocks_segment(v(0.0, 1.25), v(2.0, 1.25)), "along the top edge");
        assert!(!r.blocks_segment(v(0.75, 0.0), v(0.75, 2.0)), "along the left edge");
        assert!(!r.blocks_segment(v(1.0, 1.5), v(1.5, 1.0)), "through the corner (1.25, 1.25)");
        assert!(!r.blocks_segment(v(0.0, 1.0), v(0.75, 1.0)), "ending on the boundary");
        // Just inside the boundary does pass through.
        assert!(r.blocks_segment(v(0.0, 1.2499), v(2.0, 1.2499)), "a hair inside the top edge");
        // An endpoint inside, both inside, across.
        assert!(r.blocks_segment(v(1.0, 1.0), v(3.0, 3.0)));
        assert!(r.blocks_segment(v(3.0, 3.0), v(1.0, 1.0)));
        assert!(r.blocks_segment(v(0.9, 0.9), v(1.1, 1.1)));
        assert!(r.blocks_segment(v(1.0, 0.0), v(1.0, 2.0)), "vertical, across");
        // Zero length: blocked exactly when the point is inside.
        assert!(r.blocks_segment(v(1.0, 1.0), v(1.0, 1.0)));
        assert!(!r.blocks_segment(v(2.0, 2.0), v(2.0, 2.0)));
        // Short of the rectangle, on the line that would cross it.
        assert!(!r.blocks_segment(v(0.0, 1.0), v(0.7, 1.0)));
    }

    #[test]
    fn ray_exit_from_inside() {
        let b = Rect { min: Vec2::zeros(), max: Vec2::new(3.0, 3.0) };
        assert!((ray_exit(&b, Vec2::new(1.0, 1.0), Vec2::x()) - 2.0).abs() < 1e-12);
        assert!((ray_exit(&b, Vec2::new(1.0, 1.0), -Vec2::y()) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_grid_knows_its_widest_cell() {
        let b = |w: f64, h: f64| Rect { min: Vec2::new(-2.0, 3.0), max: Vec2::new(-2.0 + w, 3.0 + h) };
        assert_eq!(Grid::new(b(10.0, 4.0), 0.5).widest_cell_m(), 0.5);
        // 4,095 cells of a metre, then the last column takes the remaining 905 m.
        assert_eq!(Grid::new(b(5000.0, 4.0), 1.0).widest_cell_m(), 905.0);
        assert_eq!(Grid::new(b(4.0, 6000.0), 1.0).widest_cell_m(), 1905.0);
    }

    #[test]
    fn grid_finds_neighbours() {
        let b = Rect { min: Vec2::zeros(), max: Vec2::new(10.0, 10.0) };
        let mut g = Grid::new(b, 1.0);
        let pts = [Vec2::new(0.5, 0.5), Vec2::new(5.0, 5.0), Vec2::new(5.4, 5.2), Vec2::new(9.9, 9.9)];
        g.rebuild(pts.iter().enumerate().map(|(i, p)| (i as u32, *p)));
        let mut near = Vec::new();
        g.for_each_near(Vec2::new(5.1, 5.1), 0.5, |i| near.push(i));
        near.sort();
        assert_eq!(near, vec![1, 2]);
        // A rebuild replaces everything; within a cell the order of insertion is kept.
        g.rebuild([(7, Vec2::new(5.5, 5.5)), (3, Vec2::new(5.1, 5.9)), (9, Vec2::new(0.2, 0.2))].into_iter());
        let mut near = Vec::new();
        g.for_each_near(Vec2::new(5.5, 5.5), 0.1, |i| near.push(i));
        assert_eq!(near, vec![7, 3]);
        let mut all = Vec::new();
        g.for_each_near(Vec2::new(5.0, 5.0), 100.0, |i| all.push(i));
        assert_eq!(all, vec![9, 7, 3], "cells in order, each item once");
    }

    /// [`RectIndex::first_containing`] must answer as this does.
    fn first_by_scan(rects: &[Rect], p: Vec2) -> Option<usize> {
        rects.iter().position(|r| r.contains(p))
    }

    /// Points where an index could go wrong: each rectangle's corners and centre, a hair either
    /// side of each corner, the cell boundaries near them, outside the grid, and not numbers.
    fn probes(bounds: &Rect, rects: &[Rect]) -> Vec<Vec2> {
        let mut xs = vec![bounds.min.x, bounds.max.x, bounds.min.x - 1.0, bounds.max.x + 1.0, f64::NAN, f64::INFINITY];
        let mut ys = vec![bounds.min.y, bounds.max.y, bounds.min.y - 1.0, bounds.max.y + 1.0, f64::NAN, -f64::INFINITY];
        for r in rects {
            for v in [r.min.x, r.max.x] {
                xs.extend([v, v.next_up(), v.next_down()]);
            }
            for v in [r.min.y, r.max.y] {
                ys.extend([v, v.next_up(), v.next_down()]);
            }
            xs.push(r.center().x);
            ys.push(r.center().y);
        }
        let mut points: Vec<Vec2> = Vec::new();
        for (k, &x) in xs.iter().enumerate() {
            // Every x with a spread of the ys (all of them would be quadratic in the rectangles).
            for &y in ys.iter().skip(k % 3).step_by(3) {
                points.push(Vec2::new(x, y));
            }
        }
        points
    }

    #[test]
    fn a_rect_index_answers_the_first_rect_that_contains_a_point_as_a_scan_does() {
        // 5 x 3 m: cells of 5/64 m. Rectangles with edges on cell boundaries (exact multiples of
        // the cell), overlapping ones (the first in the list wins), one bigger than the arena,
        // one half outside, one outside, one a single point, one with min > max, one not a number.
        let bounds = Rect { min: Vec2::new(-1.0, 2.0), max: Vec2::new(4.0, 5.0) };
        let cell = 5.0 / 64.0;
        let at = |x: f64, y: f64, w: f64, h: f64| Rect { min: Vec2::new(x, y), max: Vec2::new(x + w, y + h) };
        let rects = vec![
            at(-1.0 + 3.0 * cell, 2.0 + 5.0 * cell, 4.0 * cell, 2.0 * cell),
            at(-1.0 + 5.0 * cell, 2.0 + 6.0 * cell, 4.0 * cell, 4.0 * cell),
            at(0.5, 3.0, 0.3, 0.3),
            at(0.6, 3.1, 0.3, 0.3),
            at(-3.0, 1.0, 10.0, 10.0),
            at(3.8, 4.8, 1.0, 1.0),
            at(10.0, 10.0, 1.0, 1.0),
            at(1.0, 4.0, 0.0, 0.0),
            Rect { min: Vec2::new(2.0, 3.0), max: Vec2::new(1.9, 3.5) },
            Rect { min: Vec2::new(f64::NAN, 3.0), max: Vec2::new(2.0, 3.5) },
        ];
        for n in [0, 1, 2, 4, rects.len()] {
            // (Without the big rectangle, most points are in none.)
            let list: Vec<Rect> = rects[..n].iter().copied().filter(|r| n < 5 || r.size().x != 10.0).collect();
            let index = RectIndex::new(bounds, list.iter().copied());
            for p in probes(&bounds, &list) {
                assert_eq!(index.first_containing(p), first_by_scan(&list, p), "{n} rects, at {p:?}");
            }
        }
        // The point rectangle and the corners of the first: found on their very boundary.
        let index = RectIndex::new(bounds, rects.iter().copied());
        assert_eq!(index.first_containing(Vec2::new(1.0, 4.0)), Some(4), "the big one comes first");
        let index = RectIndex::new(bounds, rects[..4].iter().copied().chain([rects[7]]));
        assert_eq!(index.first_containing(Vec2::new(1.0, 4.0)), Some(4));
        assert_eq!(index.first_containing(rects[0].min), Some(0));
        assert_eq!(index.first_containing(Vec2::new(rects[0].min.x.next_down(), rects[0].min.y)), None);
        assert_eq!(index.first_containing(rects[0].max), Some(0));
        assert_eq!(
            index.first_containing(Vec2::new(rects[0].max.x.next_up(), rects[0].max.y)),
            Some(1),
            "into the next"
        );
        // Overlap: the earlier of the two.
        assert_eq!(index.first_containing(Vec2::new(0.65, 3.15)), Some(2));
        assert_eq!(index.first_containing(Vec2::new(0.85, 3.35)), Some(3));
        // A point in no rectangle's cells compares with none of them.
        assert_eq!(index.candidates(Vec2::new(3.5, 2.5)), Some(0));
        assert_eq!(index.candidates(Vec2::new(0.65, 3.15)), Some(2));
        assert_eq!(index.candidates(Vec2::new(f64::NAN, 3.0)), None, "searched whole");
        // Bounds of no size, or not numbers: every point is searched through the whole list.
        for b in [
            Rect { min: Vec2::new(1.0, 1.0), max: Vec2::new(1.0, 1.0) },
            Rect { min: Vec2::repeat(f64::NAN), max: Vec2::repeat(1.0) },
        ] {
            let index = RectIndex::new(b, rects.iter().copied());
            for p in probes(&bounds, &rects) {
                assert_eq!(index.first_containing(p), first_by_scan(&rects, p), "bounds {b:?}, at {p:?}");
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
        #[test]
        fn a_rect_index_of_random_spots_answers_as_a_scan_does(
            (w, h) in (0.5f64..40.0, 0.5f64..40.0),
            spots in proptest::collection::vec((0.0f64..1.1, 0.0f64..1.1, 0.0f64..0.2, 0.0f64..0.2), 0..40),
            points in proptest::collection::vec((-0.05f64..1.05, -0.05f64..1.05), 0..100),
        ) {
            let bounds = Rect { min: Vec2::new(-0.5 * w, 1.0), max: Vec2::new(0.5 * w, 1.0 + h) };
            let rects: Vec<Rect> = spots
                .iter()
                .map(|&(x, y, sw, sh)| {
                    let min = bounds.min + Vec2::new(x * w, y * h);
                    Rect { min, max: min + Vec2::new(sw * w, sh * h) }
                })
                .collect();
            let index = RectIndex::new(bounds, rects.iter().copied());
            let random = points.iter().map(|&(x, y)| bounds.min + Vec2::new(x * w, y * h));
            for p in random.chain(probes(&bounds, &rects)) {
                proptest::prop_assert_eq!(index.first_containing(p), first_by_scan(&rects, p), "at {:?}", p);
            }
        }
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
