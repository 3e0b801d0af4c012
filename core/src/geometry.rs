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
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// A uniform grid over a rectangle, holding item indices per cell. Rebuilt whole each time;
/// its buffers are kept between rebuilds so steady-state use does not allocate.
#[derive(Debug, Clone)]
pub struct Grid {
    origin: Vec2,
    cell_m: f64,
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
        Self {
            origin: bounds.min,
            cell_m,
            cols,
            rows,
            starts: vec![0; cols * rows + 1],
            items: Vec::new(),
            keyed: Vec::new(),
            cursor: vec![0; cols * rows + 1],
        }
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

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
