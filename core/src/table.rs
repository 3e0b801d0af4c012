//! The private message (PAPER M1, PAPER M2, PAPER M3): a table with one row per known spot, its updates, the
//! merge of a received table, and its compact wire encoding.
//!
//! ## Recognising the same spot
//! Robots estimate spot centres independently (PAPER M2), so two rows describe the same spot
//! when they have the same color and their centres are closer than [`MATCH_RADIUS_M`] (half a
//! 30 cm spot's side). Estimates are within about a centimetre of the truth and spots never
//! overlap, so two different spots of one color have centres at least a side apart and are never
//! confused, while two estimates of one spot always match.
//!
//! ## Merge (PAPER M3)
//! Rows of the received table are taken in the sender's order. A row we do not have is appended
//! with hop + 1. A row we have is replaced when the received time is greater: by default whole,
//! its hop count the received one + 1, as the paper says ("it will be replaced"). Ours, a
//! scenario value ([`HopRule::Smaller`], `method.merge_hops = "smaller"`): the replacement takes
//! the received state but keeps the smaller of our hop count and the received one + 1, so that
//! hops measure the relay distance from the discoverer rather than from the last robot that
//! updated the row.

use serde::{Deserialize, Serialize};

use crate::scenario::Color;

/// Two estimates of one spot are closer than this; two spots are farther apart.
pub const MATCH_RADIUS_M: f64 = 0.15;
/// The least number whose square root is [`MATCH_RADIUS_M`] or more: the root is correctly
/// rounded, so never smaller for a larger number, and `s.sqrt() < MATCH_RADIUS_M` holds exactly
/// when `s < MATCH_SQUARE_LIMIT`, for every `s` (NaN included: both false). It is the number just
/// below `MATCH_RADIUS_M * MATCH_RADIUS_M` (tested: its root is the radius or more, the root of
/// the number just below it is less).
const MATCH_SQUARE_LIMIT: f64 = f64::from_bits(0x3f97_0a3d_70a3_d709);

/// Is the distance whose square is `square` below [`MATCH_RADIUS_M`]? (Exactly the root's
/// answer: see [`MATCH_SQUARE_LIMIT`].)
fn within_match(square: f64) -> bool {
    square < MATCH_SQUARE_LIMIT
}

/// Rows a table may hold; a received table with more is refused.
pub const MAX_ROWS: usize = 256;
/// Wire format: a magic byte and a version byte, then the rows.
pub const WIRE_MAGIC: u8 = 0xC4;
/// Version 2 added the sender's claim (see [`Claim`]).
pub const WIRE_VERSION: u8 = 2;

/// What a deployed worker says of itself with its table: it works in the spot of row `row`
/// of the table it sends, since tick `since`. *Reading* of PAPER W7 ("aware of this occurrence
/// by the messages received from other deployed robots in that spot"): robots in one spot hear
/// each other (PAPER E4: the radio reaches across a spot), so each knows who else works there and
/// since when, and the count of a spot no longer rests on rows that concurrent joins overwrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Claim {
    pub row: u16,
    pub since: u64,
}

/// One row: the 10 fields of PAPER M1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Field 1: whether the spot is occupied by at least one robot.
    pub occupied: bool,
    /// Fields 2-4: the spot's estimated centre (GPS frame, metres); z is the floor, 0.
    pub x_m: f32,
    pub y_m: f32,
    pub z_m: f32,
    /// Field 5: total capacity in workers.
    pub capacity: u16,
    /// Field 6: robots currently deployed.
    pub deployed: u16,
    /// Field 7: robots still needed.
    pub needed: u16,
    /// Field 8: hops from the robot that discovered it.
    pub hops: u16,
    /// Field 9: time of the last update, in ticks since the start.
    pub time: u64,
    /// Field 10: 0 black, 1 green.
    pub color: Color,
}

impl Row {
    /// A newly discovered spot (PAPER M2): hop 0, time now, nobody deployed yet.
    pub fn discovered(color: Color, center: [f64; 2], capacity: u16, now: u64) -> Self {
        Row {
            occupied: false,
            x_m: center[0] as f32,
            y_m: center[1] as f32,
            z_m: 0.0,
            capacity,
            deployed: 0,
            needed: capacity,
            hops: 0,
            time: now,
            color,
        }
    }

    /// Whether two rows are the same bit for bit (floats by their bits: `0.0` and `-0.0` differ).
    pub fn same_bits(&self, other: &Row) -> bool {
        let floats = |r: &Row| [r.x_m.to_bits(), r.y_m.to_bits(), r.z_m.to_bits()];
        let Row { occupied, capacity, deployed, needed, hops, time, color, .. } = *self;
        floats(self) == floats(other)
            && (occupied, capacity, deployed, needed, hops, time, color)
                == (other.occupied, other.capacity, other.deployed, other.needed, other.hops, other.time, other.color)
    }

    /// Whether the centre's three coordinates are finite (as every received row's must be).
    fn finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.z_m.is_finite()
    }

    pub fn center(&self) -> [f64; 2] {
        [f64::from(self.x_m), f64::from(self.y_m)]
    }

    pub fn distance_to(&self, p: [f64; 2]) -> f64 {
        self.squared_distance_to(p).sqrt()
    }

    /// The square of [`Row::distance_to`] (its root is that distance, bit for bit).
    fn squared_distance_to(&self, p: [f64; 2]) -> f64 {
        let c = self.center();
        (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2)
    }

    /// Same spot as another estimate? (see the module docs)
    pub fn same_spot(&self, color: Color, center: [f64; 2]) -> bool {
        if self.color != color {
            return false;
        }
        // The distance is at least |dx| and at least |dy|, in floating point too (the root of
        // a square is the number, and adding a square never makes a sum smaller), so a row
        // farther than the radius along an axis is refused without the root: the same answer,
        // and what makes merging a table into a table of hundreds of rows affordable.
        let (dx, dy) = (f64::from(self.x_m) - center[0], f64::from(self.y_m) - center[1]);
        // And the root itself is not taken: the distance is below the radius exactly when its
        // square is below `MATCH_SQUARE_LIMIT` (the root was a fifth of a merge at 1,000 workers).
        dx.abs() < MATCH_RADIUS_M && dy.abs() < MATCH_RADIUS_M && within_match(self.squared_distance_to(center))
    }

    /// Does the square this row describes (side from its capacity, PAPER E2) contain `p`,
    /// allowing `margin_m`?
    pub fn covers(&self, p: [f64; 2], margin_m: f64) -> bool {
        let half = (f64::from(self.capacity) * 0.03).sqrt() / 2.0 + margin_m;
        let c = self.center();
        (p[0] - c[0]).abs() <= half && (p[1] - c[1]).abs() <= half
    }
}

/// The private message.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(from = "Rows")]
pub struct Table {
    rows: Vec<Row>,
    /// Where the rows' spots are, for [`Table::find`]; a function of `rows`, never serialized.
    #[serde(skip)]
    places: Places,
    /// The rows by their exact centres, for [`Table::find`]; a function of `rows` too.
    #[serde(skip)]
    exact: Exact,
    /// How many times the rows have changed (or may have): the same count means the same rows,
    /// so that a sender whose table has not changed since its last flood need not encode it
    /// again. Never serialized (a table read back starts a count of its own).
    #[serde(skip)]
    edits: u64,
    /// How many merges moved a row's centre (see [`Table::merge_changed`]). Never serialized.
    #[serde(skip)]
    moves: u64,
    /// Rows [`Table::merge_changed`] passed over, for tests to see that it does.
    #[cfg(test)]
    #[serde(skip)]
    pub(crate) passed_over: u64,
}

/// How a table is serialized: its rows only.
#[derive(Deserialize)]
struct Rows {
    rows: Vec<Row>,
}

impl From<Rows> for Table {
    fn from(r: Rows) -> Self {
        let mut t = Table::new();
        for row in r.rows {
            t.push(row);
        }
        t
    }
}

impl PartialEq for Table {
    fn eq(&self, other: &Self) -> bool {
        self.rows == other.rows
    }
}

/// A table's rows filed by where their spots are, for [`Table::find`].
///
/// Merging a table compares every received row with the rows of ours (PAPER M3): at a thousand
/// workers, tables full at 256 rows and most received spots unknown to us, searching every row
/// was nearly half of an in-process tick (`perf`). Here the x axis is cut into strips of
/// [`STRIP_M`], twice the match radius, and each row is filed, by its colour, in one of
/// [`BUCKETS`] buckets by its strip (strips `BUCKETS` apart share a bucket). A row that matches a
/// point lies within the radius of it along x, so in the point's strip or the one on either side:
/// three buckets hold every candidate. A bucket is a chain of row indices in ascending order
/// (`head`, then `next`), so the first match of each chain is its smallest, and the smallest of
/// the three is the first row of the table that matches, as a search of every row would find.
#[derive(Debug, Clone)]
struct Places {
    /// The first row of each bucket, per colour ([`Color::code`]); [`NONE`] for an empty one.
    head: [[u16; BUCKETS]; 2],
    /// The last row of each bucket (where a new row, the largest index, goes).
    tail: [[u16; BUCKETS]; 2],
    /// For each row, the next row of its bucket.
    next: Vec<u16>,
    /// For each row, its bucket.
    bucket: Vec<u8>,
}

/// Buckets per colour (a power of two, more than the three a search reads).
const BUCKETS: usize = 64;
/// The width of a strip: twice [`MATCH_RADIUS_M`], so that a point and a row within the radius
/// of it along x are in one strip or in neighbouring ones, with the rounding of the division to
/// spare (it is far below half a strip for any |x| < [`FAR_M`]).
const STRIP_M: f64 = 2.0 * MATCH_RADIUS_M;
/// Points this far out (and points that are not numbers) are searched row by row.
const FAR_M: f64 = 1e9;
/// The end of a chain.
const NONE: u16 = u16::MAX;

/// The strip of x: the floor of x / [`STRIP_M`] (saturating far out, 0 for NaN; never used for
/// |x| ≥ [`FAR_M`] searches), without `f64::floor`, which is a call into libm on the baseline
/// x86-64 target (2 % of an in-process tick at a thousand workers).
fn strip(x: f64) -> i64 {
    let q = x / STRIP_M;
    let t = q as i64;
    if (t as f64) > q { t.saturating_sub(1) } else { t }
}

fn bucket_of(strip: i64) -> usize {
    strip.rem_euclid(BUCKETS as i64) as usize
}

impl Default for Places {
    fn default() -> Self {
        Places { head: [[NONE; BUCKETS]; 2], tail: [[NONE; BUCKETS]; 2], next: Vec::new(), bucket: Vec::new() }
    }
}

impl Places {
    /// File row `i` (the last so far) of `r`'s colour at `r`'s centre.
    fn push(&mut self, i: usize, r: &Row) {
        let (c, b) = (usize::from(r.color.code()), bucket_of(strip(f64::from(r.x_m))));
        let i = i as u16;
        self.next.push(NONE);
        self.bucket.push(b as u8);
        match self.tail[c][b] {
            NONE => self.head[c][b] = i,
            last => self.next[usize::from(last)] = i,
        }
        self.tail[c][b] = i;
    }

    /// Row `i` (of `r`'s colour) now has its centre at `r`'s: file it again if its bucket changed.
    fn moved(&mut self, i: usize, r: &Row) {
        let (c, b) = (usize::from(r.color.code()), bucket_of(strip(f64::from(r.x_m))));
        let old = usize::from(self.bucket[i]);
        if old == b {
            return;
        }
        // Out of the old chain.
        let mut prev = NONE;
        let mut k = self.head[c][old];
        while usize::from(k) != i {
            prev = k;
            k = self.next[usize::from(k)];
        }
        let after = self.next[i];
        match prev {
            NONE => self.head[c][old] = after,
            p => self.next[usize::from(p)] = after,
        }
        if after == NONE {
            self.tail[c][old] = prev;
        }
        // Into the new one, in order.
        let (mut prev, mut k) = (NONE, self.head[c][b]);
        while k != NONE && usize::from(k) < i {
            prev = k;
            k = self.next[usize::from(k)];
        }
        self.next[i] = k;
        match prev {
            NONE => self.head[c][b] = i as u16,
            p => self.next[usize::from(p)] = i as u16,
        }
        if k == NONE {
            self.tail[c][b] = i as u16;
        }
        self.bucket[i] = b as u8;
    }

    fn reserve(&mut self, rows: usize) {
        self.next.reserve(rows);
        self.bucket.reserve(rows);
    }
}

/// The rows filed by their centres bit for bit, and for each row where [`Table::search`] finds its
/// own centre, so that looking for a centre that is exactly a row's takes one look instead of a
/// search.
///
/// [`Table::find`] is a function of the rows and the point asked for; every row's centre is a
/// point, and a point that is bit for bit a row's centre has that row's answer. Centres travel
/// as they are (a merge copies a received row's), so nearly every row received has the centre of
/// a row of ours: at a thousand workers the search was two fifths of an in-process tick, most of
/// it waiting for the rows it compared to come from memory, four of them a search. Each row's
/// answer depends on the centres of the rows before it only: it is set when the row is
/// appended, and every answer is worked out again when a merge moves a row's centre (which the
/// runs measured never do: estimates of a spot travel as the discoverer's).
#[derive(Debug, Clone, Default)]
struct Exact {
    /// Open addressing by [`exact_key`], a power of two long (empty until the first row) and at
    /// most half full: each slot [`EMPTY`] or a filed centre's tag (32 bits of its hash, so
    /// that a slot of another centre is passed over without reading its row), the search's
    /// answer for it and its row (16 bits each). The first row with a centre is filed; rows
    /// whose centre is not a number are not (no point is within reach of them).
    slots: Vec<u64>,
}

/// An empty slot of [`Exact`].
const EMPTY: u64 = u64::MAX;

/// The exact key of a centre of `color`: the bits of its coordinates as `f32` (what a row
/// holds), `None` for a point that is not exactly a pair of `f32`s or is not a number.
fn exact_key(color: Color, center: [f64; 2]) -> Option<(u32, u32, u8)> {
    let (x, y) = (center[0] as f32, center[1] as f32);
    let exact = f64::from(x).to_bits() == center[0].to_bits() && f64::from(y).to_bits() == center[1].to_bits();
    (exact && x.is_finite() && y.is_finite()).then(|| (x.to_bits(), y.to_bits(), color.code()))
}

fn key_of(r: &Row) -> (u32, u32, u8) {
    (r.x_m.to_bits(), r.y_m.to_bits(), r.color.code())
}

impl Exact {
    /// Where the probe for `key` starts among `len` slots (the top bits of a multiplicative
    /// hash), and its tag (32 bits of a second mix: the low bits of a product depend on the low
    /// bits of the key only, which centres on one line of spots share).
    fn place(key: (u32, u32, u8), len: usize) -> (usize, u64) {
        let h = ((u64::from(key.0) << 32 | u64::from(key.1)) ^ u64::from(key.2)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let tag = (h ^ h >> 32).wrapping_mul(0xff51_afd7_ed55_8ccd) >> 32;
        ((h >> (64 - len.trailing_zeros())) as usize, tag)
    }

    /// The search's answer for the centre `key`, if a row with exactly that centre is filed.
    fn get(&self, rows: &[Row], key: (u32, u32, u8)) -> Option<usize> {
        self.probe(rows, key).0
    }

    /// [`Exact::get`], and how many slots and rows it read (what the hash and the tags save).
    fn probe(&self, rows: &[Row], key: (u32, u32, u8)) -> (Option<usize>, usize, usize) {
        match self.seek(rows, key) {
            Some(Seek { slot, found: true, slots, read }) => {
                (Some(((self.slots[slot] >> 16) & 0xffff) as usize), slots, read)
            }
            Some(Seek { slots, read, .. }) => (None, slots, read),
            None => (None, 0, 0),
        }
    }

    /// Probe for `key`: the slot that holds it, or else the empty slot where it would go
    /// (`None` before there are slots).
    fn seek(&self, rows: &[Row], key: (u32, u32, u8)) -> Option<Seek> {
        let len = self.slots.len();
        if len == 0 {
            return None;
        }
        let (mut k, tag) = Self::place(key, len);
        let (mut slots, mut read) = (0, 0);
        loop {
            let slot = self.slots[k];
            slots += 1;
            if slot == EMPTY {
                return Some(Seek { slot: k, found: false, slots, read });
            }
            if slot >> 32 == tag {
                read += 1;
                if rows.get((slot & 0xffff) as usize).is_some_and(|r| key_of(r) == key) {
                    return Some(Seek { slot: k, found: true, slots, read });
                }
            }
            k = (k + 1) & (len - 1);
        }
    }

    /// File row `i`, whose centre is a number and gets `answer` from the search, unless a row
    /// with that centre is filed already.
    fn file(&mut self, rows: &[Row], i: usize, answer: usize) {
        let key = key_of(&rows[i]);
        if let Some(Seek { slot, found: false, .. }) = self.seek(rows, key) {
            let (_, tag) = Self::place(key, self.slots.len());
            self.slots[slot] = tag << 32 | (answer as u64) << 16 | i as u64;
        }
    }

    /// Slots for `rows` rows at most half full.
    fn slots_for(rows: usize) -> usize {
        (2 * rows).next_power_of_two().max(16)
    }

    /// Slots for `rows` rows; true when they are new (empty: every row to be filed again).
    fn reserve(&mut self, rows: usize) -> bool {
        let want = Self::slots_for(rows);
        let grows = self.slots.len() < want;
        if grows {
            self.slots = vec![EMPTY; want];
        }
        grows
    }
}

/// Where [`Exact::seek`] stopped: at `slot`, holding the key sought (`found`) or empty; and how
/// many slots and rows it read on the way.
#[derive(Debug, Clone, Copy)]
struct Seek {
    slot: usize,
    found: bool,
    slots: usize,
    read: usize,
}

/// PAPER M3: the hop count a replaced row gets.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HopRule {
    /// The paper's: the received row replaces ours whole, its hop count one more than the
    /// sender's.
    #[default]
    Received,
    /// Ours: the received state with the smaller of our hop count and the received one + 1.
    Smaller,
}

/// What a merge changed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MergeOutcome {
    pub added: usize,
    pub replaced: usize,
}

impl MergeOutcome {
    pub fn changed(&self) -> bool {
        self.added + self.replaced > 0
    }
}

impl Table {
    pub fn new() -> Self {
        Self::default()
    }

    /// Room for `rows` rows (at most [`MAX_ROWS`]), so that learning of spots allocates nothing.
    pub fn reserve(&mut self, rows: usize) {
        let more = rows.min(MAX_ROWS).saturating_sub(self.rows.len());
        self.rows.reserve(more);
        self.places.reserve(more);
        if self.exact.reserve(rows.min(MAX_ROWS)) {
            self.refile();
        }
    }

    /// File every row again by its exact centre and work out each one's answer afresh.
    fn refile(&mut self) {
        self.exact.slots.fill(EMPTY);
        for i in 0..self.rows.len() {
            self.note(i);
        }
    }

    /// File row `i` (filed by place already) by its exact centre, with the search's answer.
    fn note(&mut self, i: usize) {
        let r = self.rows[i];
        if r.x_m.is_finite() && r.y_m.is_finite() {
            // A row matches its own centre: the search finds it or a row before it.
            let answer = self.search(r.color, r.center()).0.unwrap_or(i);
            self.exact.file(&self.rows, i, answer);
        }
    }

    /// Append a row (the caller keeps to [`MAX_ROWS`]).
    fn push(&mut self, row: Row) {
        self.places.push(self.rows.len(), &row);
        self.rows.push(row);
        self.edits += 1;
        if self.exact.reserve(self.rows.len()) {
            self.refile();
        } else {
            self.note(self.rows.len() - 1);
        }
    }

    /// Changes to the rows so far: the rows are the same as long as this is (see `edits`).
    pub fn edits(&self) -> u64 {
        self.edits
    }

    /// Row `i`, to be changed.
    fn edit(&mut self, i: usize) -> Option<&mut Row> {
        let r = self.rows.get_mut(i)?;
        self.edits += 1;
        Some(r)
    }

    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    pub fn get(&self, i: usize) -> Option<&Row> {
        self.rows.get(i)
    }

    /// The row describing the spot of `color` centred near `center`: the first row of which
    /// [`Row::same_spot`] holds, looked for in the three buckets that can hold it (see
    /// [`Places`]).
    pub fn find(&self, color: Color, center: [f64; 2]) -> Option<usize> {
        if let Some(first) = exact_key(color, center).and_then(|key| self.exact.get(&self.rows, key)) {
            debug_assert_eq!(Some(first), self.search(color, center).0, "the answer kept for {center:?}");
            return Some(first);
        }
        self.search(color, center).0
    }

    /// [`Table::find`], and how many rows it compared with `center` (what the buckets save).
    fn search(&self, color: Color, center: [f64; 2]) -> (Option<usize>, usize) {
        let near = center[0].abs() < FAR_M;
        if !near {
            return (self.rows.iter().position(|r| r.same_spot(color, center)), self.rows.len());
        }
        let (c, s) = (usize::from(color.code()), strip(center[0]));
        let (mut first, mut compared) = (None, 0);
        for d in [-1, 0, 1] {
            let mut k = self.places.head[c][bucket_of(s + d)];
            while k != NONE {
                let i = usize::from(k);
                if first.is_some_and(|f| i > f) {
                    break;
                }
                compared += 1;
                if self.rows[i].same_spot(color, center) {
                    first = Some(i);
                    break;
                }
                k = self.places.next[i];
            }
        }
        (first, compared)
    }

    /// The row of `color` whose square contains the point `p` (a robot standing in a spot).
    pub fn find_covering(&self, color: Color, p: [f64; 2]) -> Option<usize> {
        self.rows.iter().position(|r| r.color == color && r.covers(p, 0.02))
    }

    /// PAPER M2: record a newly discovered spot. Returns its row index (the existing one when
    /// the spot is already known). A full table keeps its rows.
    pub fn discover(&mut self, row: Row) -> Option<usize> {
        if let Some(i) = self.find(row.color, row.center()) {
            return Some(i);
        }
        if self.rows.len() >= MAX_ROWS {
            return None;
        }
        self.push(row);
        Some(self.rows.len() - 1)
    }

    /// PAPER M2: a robot joins spot `i`: one more deployed, one fewer needed, time now.
    pub fn join(&mut self, i: usize, now: u64) {
        if let Some(r) = self.edit(i) {
            r.deployed = r.deployed.saturating_add(1);
            r.needed = r.needed.saturating_sub(1);
            r.occupied = true;
            r.time = r.time.max(now);
        }
    }

    /// PAPER M2 (reading): a robot leaves spot `i`: one fewer deployed, one more needed.
    pub fn leave(&mut self, i: usize, now: u64) {
        if let Some(r) = self.edit(i) {
            r.deployed = r.deployed.saturating_sub(1);
            r.needed = r.capacity.saturating_sub(r.deployed);
            r.occupied = r.deployed > 0;
            r.time = r.time.max(now);
        }
    }

    /// PAPER M2, PAPER W7 (reading): the robots working in spot `i` know that at least `deployed` of
    /// them are there (they hear each other's claims): a smaller count is raised, with time
    /// now, so that the truth spreads (PAPER M3). Never lowered: a robot that failed in a spot still
    /// holds its place (PAPER F1).
    pub fn count_at_least(&mut self, i: usize, deployed: u16, now: u64) {
        if self.rows.get(i).is_some_and(|r| deployed > r.deployed)
            && let Some(r) = self.edit(i)
        {
            r.deployed = deployed;
            r.needed = r.capacity.saturating_sub(deployed);
            r.occupied = true;
            r.time = r.time.max(now);
        }
    }

    /// PAPER M3: merge a received table by the paper's hop rule (see the module docs).
    pub fn merge(&mut self, received: &[Row]) -> MergeOutcome {
        self.merge_by(received, HopRule::Received)
    }

    /// PAPER M3: merge a received table, replaced rows getting their hop count by `hops`.
    pub fn merge_by(&mut self, received: &[Row], hops: HopRule) -> MergeOutcome {
        let mut out = MergeOutcome::default();
        for r in received {
            self.merge_row(r, hops, &mut out);
        }
        out
    }

    /// Whether `received` (a sender's table) lacks something of ours: a row of ours that no
    /// received row of the same spot matches at the same time or later. `covered` is scratch
    /// space. With [`Table::merge_by`] of the same rows it tells whether the two tables differ
    /// (PAPER K1: a station answers a message "not similar to its private message").
    pub fn lacks(&self, received: &[Row], covered: &mut Vec<bool>) -> bool {
        covered.clear();
        covered.resize(self.rows.len(), false);
        let mut left = self.rows.len();
        for r in received {
            if let Some(i) = self.find(r.color, r.center())
                && !covered[i]
                && r.time >= self.rows[i].time
            {
                covered[i] = true;
                left -= 1;
            }
        }
        left > 0
    }

    /// How many merges moved a row's centre so far.
    pub fn moves(&self) -> u64 {
        self.moves
    }

    /// PAPER M3: [`Table::merge`] of `received`, a sender's table, by a receiver that merged the
    /// sender's table of message `after` before and has moved no centre since, that merge
    /// included ([`Table::moves`] now what it was before that merge): the rows unchanged since
    /// that message (`since[i] <= after`, row `i` having held what it holds since message
    /// `since[i]`) are passed over until this merge moves a centre. The same outcome and the
    /// same table as merging them all: merging a row a second time changes nothing while no
    /// centre moves, because the first time left a row of ours of its centre at least as new
    /// as it (or the table full), and since then rows were only appended or made newer, and an
    /// appended row comes after every row that matched before. A move breaks that (a centre
    /// moved near another row's may now be matched first), hence the counts of moves. Most
    /// rows heard are unchanged since the sender's table the receiver merged last: nine in ten
    /// at 1,000 workers, three in four at 100.
    pub fn merge_changed(&mut self, received: &[Row], since: &[u64], after: u64, hops: HopRule) -> MergeOutcome {
        debug_assert_eq!(received.len(), since.len(), "a message number for every row");
        let moves = self.moves;
        let mut out = MergeOutcome::default();
        for (r, &s) in received.iter().zip(since) {
            if s <= after && self.moves == moves {
                debug_assert!(
                    match self.find(r.color, r.center()) {
                        Some(i) => self.rows[i].time >= r.time,
                        None => self.rows.len() >= MAX_ROWS,
                    },
                    "a row passed over would change the table: {r:?}"
                );
                #[cfg(test)]
                {
                    self.passed_over += 1;
                }
                continue;
            }
            self.merge_row(r, hops, &mut out);
        }
        out
    }

    /// PAPER M3 for one received row.
    fn merge_row(&mut self, r: &Row, rule: HopRule, out: &mut MergeOutcome) {
        match self.find(r.color, r.center()) {
            Some(i) => {
                if r.time > self.rows[i].time
                    && let Some(mine) = self.edit(i)
                {
                    let hops = match rule {
                        HopRule::Received => r.hops.saturating_add(1),
                        HopRule::Smaller => mine.hops.min(r.hops.saturating_add(1)),
                    };
                    let moves = (mine.x_m.to_bits(), mine.y_m.to_bits()) != (r.x_m.to_bits(), r.y_m.to_bits());
                    *mine = Row { hops, ..*r };
                    self.places.moved(i, r);
                    if moves {
                        // Any row's answer may be another now (see `Exact`).
                        self.refile();
                        self.moves += 1;
                    }
                    out.replaced += 1;
                }
            }
            None if self.rows.len() < MAX_ROWS => {
                self.push(Row { hops: r.hops.saturating_add(1), ..*r });
                out.added += 1;
            }
            None => {}
        }
    }

    /// The wire encoding without a claim (see [`encode_rows`]).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out, None);
        out
    }

    /// The wire encoding of this table and `claim` into `out` (cleared first).
    pub fn encode_into(&self, out: &mut Vec<u8>, claim: Option<Claim>) {
        encode_rows(&self.rows, claim, out);
    }

    /// The row a claim names, if the table has it.
    pub fn claimed(&self, claim: Claim) -> Option<&Row> {
        self.rows.get(usize::from(claim.row))
    }
}

/// The wire encoding (`out` cleared first): magic, version, the claim (a tag byte, 0 none or
/// 1, then its row and tick as varints), then the rows as a bincode sequence (its length, then
/// each row in [`WireRow`]'s field order), in bincode's standard encoding: integers as varints
/// (below 251 a byte of their own; else a tag, 251 for two bytes, 252 four, 253 eight,
/// little-endian), floats as their four little-endian bytes, a bool as 0 or 1, a `u8` as itself.
/// Written by hand, byte for byte what bincode writes (tested against it), because every agent
/// encodes its table at each flood: through bincode's serde path that was a sixth of an
/// in-process tick at a hundred workers (`perf`).
pub fn encode_rows(rows: &[Row], claim: Option<Claim>, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[WIRE_MAGIC, WIRE_VERSION]);
    match claim {
        Some(c) => {
            out.push(1);
            put_varint(out, u64::from(c.row));
            put_varint(out, c.since);
        }
        None => out.push(0),
    }
    put_varint(out, rows.len() as u64);
    // A row is at most 1 + 3·4 + 4·3 + 9 + 1 = 35 bytes.
    out.reserve(35 * rows.len());
    for r in rows {
        out.push(u8::from(r.occupied));
        for f in [r.x_m, r.y_m, r.z_m] {
            out.extend_from_slice(&f.to_le_bytes());
        }
        for v in [r.capacity, r.deployed, r.needed, r.hops] {
            put_varint(out, u64::from(v));
        }
        put_varint(out, r.time);
        out.push(r.color.code());
    }
}

/// `v` as a varint of bincode's standard encoding. The width depends on the value only, so a
/// `u16` and a `u64` of the same value are written alike.
#[inline(always)]
fn put_varint(out: &mut Vec<u8>, v: u64) {
    if v < 251 {
        out.push(v as u8);
    } else if v <= u64::from(u16::MAX) {
        out.push(251);
        out.extend_from_slice(&(v as u16).to_le_bytes());
    } else if v <= u64::from(u32::MAX) {
        out.push(252);
        out.extend_from_slice(&(v as u32).to_le_bytes());
    } else {
        out.push(253);
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Why a received payload was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("payload too short")]
    Short,
    #[error("not a chapar table (magic byte {0:#04x})")]
    Magic(u8),
    #[error("unsupported table version {0}")]
    Version(u8),
    #[error("does not decode: {0}")]
    Decode(String),
    #[error("{0} trailing bytes")]
    Trailing(usize),
    #[error("{0} rows, more than the limit of {MAX_ROWS}")]
    TooManyRows(usize),
    #[error("row {row}: {reason}")]
    BadRow { row: usize, reason: &'static str },
    #[error("the claim names row {0}, beyond the table")]
    BadClaim(u16),
    #[error("claim tag {0} is neither 0 nor 1")]
    ClaimTag(u8),
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct WireRow {
    occupied: bool,
    x_m: f32,
    y_m: f32,
    z_m: f32,
    capacity: u16,
    deployed: u16,
    needed: u16,
    hops: u16,
    time: u64,
    color: u8,
}

impl From<&Row> for WireRow {
    fn from(r: &Row) -> Self {
        WireRow {
            occupied: r.occupied,
            x_m: r.x_m,
            y_m: r.y_m,
            z_m: r.z_m,
            capacity: r.capacity,
            deployed: r.deployed,
            needed: r.needed,
            hops: r.hops,
            time: r.time,
            color: r.color.code(),
        }
    }
}

impl WireRow {
    /// Row number `row` of a received table, if its fields are plausible.
    fn checked(self, row: usize) -> Result<Row, WireError> {
        let bad = |reason| WireError::BadRow { row, reason };
        let color = Color::from_code(self.color).ok_or(bad("color is neither 0 nor 1"))?;
        let row = Row {
            occupied: self.occupied,
            x_m: self.x_m,
            y_m: self.y_m,
            z_m: self.z_m,
            capacity: self.capacity,
            deployed: self.deployed,
            needed: self.needed,
            hops: self.hops,
            time: self.time,
            color,
        };
        if !row.finite() {
            return Err(bad("centre is not finite"));
        }
        if !plausible(row.capacity, row.deployed, row.needed) {
            return Err(bad("deployed or needed inconsistent with capacity"));
        }
        Ok(row)
    }
}

/// Counts a received row may hold: no more needed than its capacity, and no more deployed than
/// four times it or 64.
fn plausible(capacity: u16, deployed: u16, needed: u16) -> bool {
    deployed <= capacity.saturating_mul(4).max(64) && needed <= capacity
}

/// Decode a received table's rows; any malformed input is an error, never a panic.
pub fn decode(bytes: &[u8]) -> Result<Vec<Row>, WireError> {
    let mut rows = Vec::new();
    decode_into(bytes, &mut rows)?;
    Ok(rows)
}

/// [`decode`] into `out` (cleared first), so that a receiver reuses one buffer: the rows are
/// read one by one from the bincode sequence (its length, then each row), nothing else is
/// allocated. Returns the sender's claim. On error `out` holds no row.
pub fn decode_into(bytes: &[u8], out: &mut Vec<Row>) -> Result<Option<Claim>, WireError> {
    out.clear();
    let done = decode_rows(bytes, out);
    if done.is_err() {
        out.clear();
    }
    done
}

/// A received table decoded once for all the receivers of its message: in process every
/// receiver of a message reads the same bytes, so the first one that needs the rows decodes
/// them ([`decode_into`]) and the others read that. Decoding is a function of the bytes alone,
/// so which receiver does it, on which thread, changes nothing. Each distinct table was decoded
/// about eight times over at 100 and at 1,000 workers (once by each receiver that had not
/// heard it), a sixth and a third of an in-process tick (`callgrind`). An agent process
/// decodes what it hears itself, as before (`MsgRef::shared` is `None` there).
///
/// With the rows, the number of the sender's message from which on each row has held what it
/// holds, from the sender's [`History`] (for [`Table::merge_changed`]).
///
/// Its buffers stay with it when its message is reused ([`Decoding::reset`]), with room for
/// the largest table there is, so that a steady-state tick allocates nothing.
pub struct Decoding {
    done: std::sync::OnceLock<Decoded>,
    /// The buffers while nothing is decoded.
    spare: std::sync::Mutex<(Vec<Row>, Vec<u64>)>,
}

/// What [`Decoding`] holds once done.
struct Decoded {
    /// The claim; `None` if the bytes do not decode (and then no rows).
    claim: Option<Option<Claim>>,
    rows: Vec<Row>,
    /// For each row, the message from which on the sender's row has held it; empty if the
    /// sender's history was not given or the bytes do not decode.
    since: Vec<u64>,
    /// The history they were taken into and the message's number there, if they were.
    taken: Option<(u64, u64)>,
    /// The digest of the bytes decoded, for debug builds to check every later call's bytes.
    #[cfg(debug_assertions)]
    digest: u64,
}

/// A received table as [`Decoding::get`] gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received<'a> {
    /// The claim; `None` if the bytes do not decode (and then no rows).
    pub claim: Option<Option<Claim>>,
    pub rows: &'a [Row],
    /// The rows as the sender's history has them; `None` without the sender's history.
    pub since: Option<Since<'a>>,
}

/// A received table's rows as the sender's [`History`] has them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Since<'a> {
    /// Which history ([`History::id`]) and the message's number in it.
    pub history: u64,
    pub seq: u64,
    /// For each row, the number of the sender's message from which on it has held what it
    /// holds.
    pub rows: &'a [u64],
}

/// The sender's side of [`Table::merge_changed`], kept in process for each sender: the rows
/// of its last table decoded, and for each row the number of the message (its tick) from
/// which on it has held what it holds, bit for bit, among the sender's messages decoded.
/// Every message a receiver merged was decoded, so a row whose number is at most that of a
/// message the receiver merged is the row it merged then — of the same history: each has a
/// number of its own in the process ([`History::id`]), which a receiver keeps with the number
/// of the message it merged, so that a record made with one history (another world's, a copied
/// delivery's) is never read against another.
#[derive(Debug)]
pub struct History {
    id: u64,
    rows: Vec<Row>,
    since: Vec<u64>,
}

impl History {
    /// A history of its own, empty, with room for a table of [`MAX_ROWS`] rows.
    pub fn new() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        History {
            id: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            rows: Vec::with_capacity(MAX_ROWS),
            since: Vec::with_capacity(MAX_ROWS),
        }
    }

    /// This history's number, unlike any other's in the process.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Take in the rows of the sender's message `seq` (later than any before), and write into
    /// `since` each row's number.
    fn take_in(&mut self, rows: &[Row], seq: u64, since: &mut Vec<u64>) {
        since.clear();
        since.extend(rows.iter().enumerate().map(|(i, r)| match self.rows.get(i) {
            Some(old) if old.same_bits(r) => self.since[i],
            _ => seq,
        }));
        self.rows.clear();
        self.rows.extend_from_slice(rows);
        self.since.clear();
        self.since.extend_from_slice(since);
    }
}

/// A sender's history as a receiver of its message `seq` (its tick) is given it.
#[derive(Debug, Clone, Copy)]
pub struct Sender<'a> {
    pub history: &'a std::sync::Mutex<History>,
    pub seq: u64,
}

/// What the receivers of a message share in process: its decoding and its sender's history
/// (none for a message the world did not send, as in a test).
#[derive(Debug, Clone, Copy)]
pub struct Shared<'a> {
    pub decoding: &'a Decoding,
    pub sender: Option<Sender<'a>>,
}

impl<'a> Shared<'a> {
    /// [`Decoding::get`].
    pub fn get(&self, bytes: &[u8]) -> Received<'a> {
        self.decoding.get(bytes, self.sender)
    }
}

impl Decoding {
    /// Nothing decoded, with room for a table of [`MAX_ROWS`] rows.
    pub fn new() -> Self {
        Decoding {
            done: std::sync::OnceLock::new(),
            spare: std::sync::Mutex::new((Vec::with_capacity(MAX_ROWS), Vec::with_capacity(MAX_ROWS))),
        }
    }

    /// The table in `bytes`, decoded by this call if no earlier call did, and taken into the
    /// sender's history (if given) then. `bytes` and `sender` are the message's: the same on
    /// every call until [`Decoding::reset`].
    pub fn get(&self, bytes: &[u8], sender: Option<Sender<'_>>) -> Received<'_> {
        let d = self.done.get_or_init(|| {
            let (mut rows, mut since) =
                std::mem::take(&mut *self.spare.lock().unwrap_or_else(std::sync::PoisonError::into_inner));
            let claim = decode_into(bytes, &mut rows).ok();
            since.clear();
            let mut taken = None;
            if let (Some(_), Some(s)) = (claim, sender) {
                let mut h = s.history.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                h.take_in(&rows, s.seq, &mut since);
                taken = Some((h.id(), s.seq));
            }
            Decoded {
                claim,
                rows,
                since,
                taken,
                #[cfg(debug_assertions)]
                digest: crate::radio::digest(bytes),
            }
        });
        #[cfg(debug_assertions)]
        debug_assert_eq!(d.digest, crate::radio::digest(bytes), "a decoding read with other bytes than it decoded");
        let since = d.taken.map(|(history, seq)| Since { history, seq, rows: &d.since });
        Received { claim: d.claim, rows: &d.rows, since }
    }

    /// Whether some call of [`Decoding::get`] decoded the bytes.
    pub fn is_done(&self) -> bool {
        self.done.get().is_some()
    }

    /// Forget what was decoded (the message will carry other bytes), keeping the buffers.
    pub fn reset(&mut self) {
        if let Some(mut d) = self.done.take() {
            d.rows.clear();
            d.since.clear();
            *self.spare.get_mut().unwrap_or_else(std::sync::PoisonError::into_inner) = (d.rows, d.since);
        }
    }
}

impl Default for History {
    fn default() -> Self {
        History::new()
    }
}

impl Default for Decoding {
    fn default() -> Self {
        Decoding::new()
    }
}

/// A copy starts with nothing decoded: what it holds is a function of the bytes beside it.
impl Clone for Decoding {
    fn clone(&self) -> Self {
        Decoding::new()
    }
}

/// Always equal: a decoding is a function of the bytes beside it, which are compared instead.
impl PartialEq for Decoding {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Decoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoding").field("done", &self.is_done()).finish()
    }
}

/// The bytes of a received table, read in bincode's standard encoding (the one
/// [`encode_rows`] writes): integers as varints (below 251 a byte of their own;
/// else a tag, 251 for two bytes, 252 four, 253 eight, little-endian, any of which a type too
/// small for it refuses), floats as their four little-endian bytes, a bool as 0 or 1, a `u8` as
/// itself. By hand, because every agent decodes every table it hears: through bincode's serde
/// path that was a fifth of an in-process tick at a thousand workers (`perf`). It accepts and
/// refuses what bincode does (tested against it).
struct Wire<'a> {
    bytes: &'a [u8],
}

/// Why [`Wire`] stopped: small, so that reading a field costs no more than the field.
#[derive(Debug, Clone, Copy)]
enum Bad {
    /// Fewer bytes left than the field needs.
    End,
    /// A varint tag too wide for the field (or no tag at all), and the widest it takes.
    Tag(u8, u8),
    /// A bool that is neither 0 nor 1.
    Bool(u8),
}

impl From<Bad> for WireError {
    fn from(b: Bad) -> Self {
        WireError::Decode(match b {
            Bad::End => "the bytes end inside a field".into(),
            Bad::Tag(tag, max) => format!("integer tag {tag} is too wide (at most {max})"),
            Bad::Bool(b) => format!("{b} is not a bool"),
        })
    }
}

/// The largest varint tag a type takes: two bytes for a `u16`, eight for a `u64`.
const TAG_U16: u8 = 251;
const TAG_U64: u8 = 253;

impl<'a> Wire<'a> {
    #[inline(always)]
    fn take<const N: usize>(&mut self) -> Result<[u8; N], Bad> {
        let (head, rest) = self.bytes.split_first_chunk::<N>().ok_or(Bad::End)?;
        self.bytes = rest;
        Ok(*head)
    }

    #[inline(always)]
    fn byte(&mut self) -> Result<u8, Bad> {
        self.take::<1>().map(|[b]| b)
    }

    /// A varint of a type whose largest tag is `max`.
    #[inline(always)]
    fn varint(&mut self, max: u8) -> Result<u64, Bad> {
        match self.byte()? {
            b @ 0..=250 => Ok(u64::from(b)),
            tag if tag > max => Err(Bad::Tag(tag, max)),
            251 => self.take::<2>().map(|b| u64::from(u16::from_le_bytes(b))),
            252 => self.take::<4>().map(|b| u64::from(u32::from_le_bytes(b))),
            _ => self.take::<8>().map(u64::from_le_bytes),
        }
    }

    #[inline(always)]
    fn u16(&mut self) -> Result<u16, Bad> {
        // A tag of at most TAG_U16 reads at most two bytes: always a u16.
        self.varint(TAG_U16).map(|v| v as u16)
    }

    #[inline(always)]
    fn u64(&mut self) -> Result<u64, Bad> {
        self.varint(TAG_U64)
    }

    #[inline(always)]
    fn f32(&mut self) -> Result<f32, Bad> {
        self.take::<4>().map(f32::from_le_bytes)
    }

    #[inline(always)]
    fn bool(&mut self) -> Result<bool, Bad> {
        match self.byte()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(Bad::Bool(b)),
        }
    }

    /// The row nearly every table is made of, read and checked as one piece: `occupied` 0 or
    /// 1, the three floats, the four counts below 128 (a byte each), the time below 251 (a byte)
    /// or below 65,536 (tag 251 and two bytes), the colour 0 or 1 — 19 or 21 bytes — and a row
    /// [`WireRow::checked`] passes. Those bytes read field by field and checked are exactly this
    /// row; anything else (a wider count or time, a bad bool or colour, a row the check refuses,
    /// too few bytes) reads nothing and is left to [`Wire::row`] and the check, which read it or
    /// say why not. Read a field at a time, a received row was over a hundred instructions, a
    /// third of the decoding at a thousand workers (`callgrind`).
    #[inline(always)]
    fn common_row(&mut self) -> Option<Row> {
        let b = self.bytes.first_chunk::<19>()?;
        let counts = [b[13], b[14], b[15], b[16]];
        if b[0] > 1 || u32::from_le_bytes(counts) & 0x8080_8080 != 0 {
            return None;
        }
        let (time, color, len) = match b[17] {
            t @ 0..=250 => (u64::from(t), b[18], 19),
            TAG_U16 => {
                let w = self.bytes.first_chunk::<21>()?;
                (u64::from(u16::from_le_bytes([w[18], w[19]])), w[20], 21)
            }
            _ => return None,
        };
        let f = |k: usize| f32::from_le_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
        let [capacity, deployed, needed, hops] = counts.map(u16::from);
        let row = Row {
            occupied: b[0] == 1,
            x_m: f(1),
            y_m: f(5),
            z_m: f(9),
            capacity,
            deployed,
            needed,
            hops,
            time,
            color: Color::from_code(color)?,
        };
        if !(row.finite() && plausible(capacity, deployed, needed)) {
            return None;
        }
        self.bytes = self.bytes.get(len..)?;
        Some(row)
    }

    /// Up to `most` rows of [`Wire::common_row`]'s shape into `out`, until one is not:
    /// how many. A loop of its own, so that the common row's few instructions are not mixed
    /// with the other fields' paths.
    fn common_rows(&mut self, out: &mut Vec<Row>, most: usize) -> usize {
        let mut n = 0;
        while n < most {
            let Some(r) = self.common_row() else { break };
            out.push(r);
            n += 1;
        }
        n
    }

    /// A row in [`WireRow`]'s field order, a field at a time.
    #[inline(always)]
    fn row(&mut self) -> Result<WireRow, Bad> {
        Ok(WireRow {
            occupied: self.bool()?,
            x_m: self.f32()?,
            y_m: self.f32()?,
            z_m: self.f32()?,
            capacity: self.u16()?,
            deployed: self.u16()?,
            needed: self.u16()?,
            hops: self.u16()?,
            time: self.u64()?,
            color: self.byte()?,
        })
    }
}

fn decode_rows(bytes: &[u8], out: &mut Vec<Row>) -> Result<Option<Claim>, WireError> {
    let [magic, version, tag, body @ ..] = bytes else {
        return Err(WireError::Short);
    };
    if *magic != WIRE_MAGIC {
        return Err(WireError::Magic(*magic));
    }
    if *version != WIRE_VERSION {
        return Err(WireError::Version(*version));
    }
    let mut wire = Wire { bytes: body };
    let claim = match tag {
        0 => None,
        1 => Some(Claim { row: wire.u16()?, since: wire.u64()? }),
        t => return Err(WireError::ClaimTag(*t)),
    };
    let len = wire.u64()?;
    // Checked before anything is read, so a hostile length costs nothing.
    if len > MAX_ROWS as u64 {
        return Err(WireError::TooManyRows(usize::try_from(len).unwrap_or(usize::MAX)));
    }
    let len = len as usize;
    // Room for as many rows as the bytes can hold, once (a hostile length asks for no more).
    out.reserve(len.min(wire.bytes.len() / 19));
    let mut row = 0;
    while row < len {
        row += wire.common_rows(out, len - row);
        if row < len {
            out.push(wire.row()?.checked(row)?);
            row += 1;
        }
    }
    if !wire.bytes.is_empty() {
        return Err(WireError::Trailing(wire.bytes.len()));
    }
    if let Some(c) = claim
        && usize::from(c.row) >= out.len()
    {
        return Err(WireError::BadClaim(c.row));
    }
    Ok(claim)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(color: Color, x: f64, y: f64, time: u64) -> Row {
        Row::discovered(color, [x, y], 3, time)
    }

    #[test]
    fn m2_a_count_is_raised_with_the_time_now_and_never_lowered_or_refreshed() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        t.count_at_least(0, 2, 9);
        let r = t.rows()[0];
        assert_eq!((r.deployed, r.needed, r.time, r.occupied), (2, 1, 9, true));
        // The same count, or a smaller one, later: nothing changes, not even the time (a row
        // whose time moved would win merges it should not).
        t.count_at_least(0, 2, 20);
        t.count_at_least(0, 1, 21);
        assert_eq!(t.rows()[0], r);
        // Out of the table: nothing happens.
        t.count_at_least(7, 3, 22);
        assert_eq!(t.rows(), &[r]);
    }

    #[test]
    fn the_streamed_encoding_is_the_bincode_sequence_and_buffers_are_reused() {
        let mut t = Table::new();
        for k in 0..40u32 {
            t.discover(row(
                if k % 2 == 0 { Color::Green } else { Color::Black },
                f64::from(k),
                0.5 * f64::from(k),
                7 * u64::from(k),
            ));
        }
        // The reference: the claim, then the whole Vec<WireRow> through bincode, as the wire
        // format is defined.
        let wire: Vec<WireRow> = t.rows().iter().map(WireRow::from).collect();
        let claim = Claim { row: 7, since: 300 };
        let config = bincode::config::standard();
        let mut reference = vec![WIRE_MAGIC, WIRE_VERSION, 1];
        reference.extend(bincode::encode_to_vec(7u16, config).expect("encodes"));
        reference.extend(bincode::encode_to_vec(300u64, config).expect("encodes"));
        reference.extend(bincode::serde::encode_to_vec(&wire, config).expect("encodes"));
        let mut buf = vec![1, 2, 3];
        t.encode_into(&mut buf, Some(claim));
        assert_eq!(buf, reference);
        let mut rows = vec![row(Color::Green, 9.0, 9.0, 1)];
        assert_eq!(decode_into(&buf, &mut rows), Ok(Some(claim)));
        assert_eq!(rows, t.rows());
        assert_eq!(t.claimed(claim), t.rows().get(7));
        let cap = rows.capacity();
        decode_into(&buf, &mut rows).expect("decodes again");
        assert_eq!(rows.capacity(), cap, "the buffer is reused");
        assert!(decode_into(&buf[..buf.len() - 1], &mut rows).is_err());
        assert!(rows.is_empty(), "no rows after an error");
        let mut long = buf.clone();
        long.push(0);
        assert_eq!(decode_into(&long, &mut rows), Err(WireError::Trailing(1)));
        long.extend([0, 0]);
        assert_eq!(decode_into(&long, &mut rows), Err(WireError::Trailing(3)), "counts every byte left over");
    }

    #[test]
    fn m1_row_has_the_ten_fields_and_m2_discovery_starts_at_hop_0() {
        let r = row(Color::Green, 1.0, 2.0, 17);
        assert_eq!((r.occupied, r.capacity, r.deployed, r.needed, r.hops, r.time), (false, 3, 0, 3, 0, 17));
        assert_eq!((r.x_m, r.y_m, r.z_m, r.color), (1.0, 2.0, 0.0, Color::Green));
    }

    #[test]
    fn m2_discover_adds_once() {
        let mut t = Table::new();
        assert_eq!(t.discover(row(Color::Green, 1.0, 1.0, 5)), Some(0));
        assert_eq!(t.discover(row(Color::Green, 1.02, 0.99, 9)), Some(0), "same spot, another estimate");
        assert_eq!(t.discover(row(Color::Black, 1.0, 1.0, 9)), Some(1), "other color is another spot");
        assert_eq!(t.len(), 2);
    }

    #[test]
    fn m2_join_and_leave_update_counts_and_time() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        t.join(0, 8);
        let r = t.rows()[0];
        assert_eq!((r.deployed, r.needed, r.time, r.occupied), (1, 2, 8, true));
        t.join(0, 9);
        t.join(0, 10);
        t.join(0, 11);
        assert_eq!((t.rows()[0].deployed, t.rows()[0].needed), (4, 0), "needed never negative");
        t.leave(0, 12);
        t.leave(0, 13);
        let r = t.rows()[0];
        assert_eq!((r.deployed, r.needed, r.time, r.occupied), (2, 1, 13, true), "two still there: occupied");
    }

    #[test]
    fn a_table_holds_at_most_max_rows_merged_decoded_or_discovered() {
        // MAX_ROWS distinct spots: a full table.
        let spots = |from: usize, n: usize| -> Vec<Row> {
            (from..from + n).map(|k| row(Color::Green, (k % 16) as f64, (k / 16) as f64, 1)).collect()
        };
        let mut full = Table::new();
        assert_eq!(full.merge(&spots(0, MAX_ROWS)), MergeOutcome { added: MAX_ROWS, replaced: 0 });
        // A new spot heard, or discovered, by a full table is not added; a known one still merges.
        let mut newer = spots(0, 1)[0];
        newer.time = 9;
        let out = full.merge(&[spots(MAX_ROWS, 1)[0], newer]);
        assert_eq!((out, full.rows().len()), (MergeOutcome { added: 0, replaced: 1 }, MAX_ROWS));
        assert_eq!(full.discover(spots(MAX_ROWS + 1, 1)[0]), None);
        // Exactly MAX_ROWS rows decode; the encoder's own output is the reference.
        let bytes = full.encode();
        assert_eq!(decode(&bytes).map(|rows| rows.len()), Ok(MAX_ROWS));
        // One more (a length prefix of MAX_ROWS + 1, the rows after it) is refused by its length.
        let config = bincode::config::standard();
        let wire: Vec<WireRow> = spots(0, MAX_ROWS + 1).iter().map(WireRow::from).collect();
        let mut over = vec![WIRE_MAGIC, WIRE_VERSION, 0];
        over.extend(bincode::serde::encode_to_vec(&wire, config).expect("encodes"));
        assert_eq!(decode(&over), Err(WireError::TooManyRows(MAX_ROWS + 1)));
    }

    #[test]
    fn m2_the_last_to_leave_leaves_the_spot_unoccupied_and_rows_can_be_read_back() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        assert_eq!(t.get(0), Some(&t.rows()[0]));
        assert_eq!(t.get(1), None);
        t.join(0, 6);
        assert!(t.rows()[0].occupied);
        t.leave(0, 7);
        let r = t.rows()[0];
        assert_eq!((r.deployed, r.needed, r.occupied), (0, 3, false));
        assert!(MergeOutcome { added: 1, replaced: 0 }.changed() && MergeOutcome { added: 0, replaced: 1 }.changed());
        assert!(!MergeOutcome::default().changed());
    }

    #[test]
    fn wire_rows_must_be_finite_and_counts_plausible() {
        let one = |f: &dyn Fn(&mut WireRow)| {
            let mut w = WireRow::from(&row(Color::Green, 1.0, 1.0, 1));
            f(&mut w);
            let mut bytes = vec![WIRE_MAGIC, WIRE_VERSION, 0];
            let config = bincode::config::standard();
            bytes.extend(bincode::encode_to_vec(1u64, config).expect("len"));
            bytes.extend(bincode::serde::encode_to_vec(w, config).expect("row"));
            decode(&bytes)
        };
        assert!(one(&|_| {}).is_ok());
        assert!(matches!(one(&|w| w.z_m = f32::NAN), Err(WireError::BadRow { row: 0, .. })), "z alone not finite");
        assert!(matches!(one(&|w| w.x_m = f32::INFINITY), Err(WireError::BadRow { .. })));
        assert!(one(&|w| w.deployed = 64).is_ok(), "up to 64 (or 4 x capacity) deployed");
        assert!(matches!(one(&|w| w.deployed = 65), Err(WireError::BadRow { .. })));
        assert!(matches!(one(&|w| w.needed = 4), Err(WireError::BadRow { .. })), "more needed than places");
    }

    #[test]
    fn m3_missing_rows_appended_in_sender_order_with_hop_plus_one() {
        let mut mine = Table::new();
        mine.discover(row(Color::Green, 0.5, 0.5, 1));
        let mut theirs = Table::new();
        theirs.discover(row(Color::Black, 2.0, 2.0, 3));
        theirs.discover(row(Color::Green, 0.51, 0.5, 1));
        theirs.discover(row(Color::Green, 2.5, 0.5, 4));
        let out = mine.merge(theirs.rows());
        assert_eq!(out, MergeOutcome { added: 2, replaced: 0 });
        let rows = mine.rows();
        assert_eq!(rows.len(), 3);
        assert_eq!((rows[1].color, rows[1].x_m, rows[1].hops), (Color::Black, 2.0, 1));
        assert_eq!((rows[2].color, rows[2].x_m, rows[2].hops), (Color::Green, 2.5, 1));
    }

    #[test]
    fn m3_newer_time_replaces() {
        let mut mine = Table::new();
        mine.discover(row(Color::Green, 0.5, 0.5, 1));
        let mut newer = row(Color::Green, 0.505, 0.5, 9);
        newer.deployed = 2;
        newer.needed = 1;
        newer.hops = 3;
        let before = mine.clone();
        let out = mine.merge(&[newer]);
        assert_eq!(out.replaced, 1);
        let r = mine.rows()[0];
        assert_eq!((r.deployed, r.needed, r.time), (2, 1, 9));
        assert_eq!(r.hops, 4, "the paper's: replaced whole, one hop more than the sender's");
        // Ours: the received state, the shorter relay distance kept.
        let mut ours = before;
        assert_eq!(ours.merge_by(&[newer], HopRule::Smaller).replaced, 1);
        let r = ours.rows()[0];
        assert_eq!((r.deployed, r.needed, r.time, r.hops), (2, 1, 9, 0));
        // Ours at 7 hops, the received row at 2: both rules give 3.
        let mut close = Table::new();
        close.discover(Row { hops: 7, ..row(Color::Green, 0.5, 0.5, 1) });
        assert_eq!(close.clone().merge(&[Row { hops: 2, ..newer }]).replaced, 1);
        for rule in [HopRule::Received, HopRule::Smaller] {
            let mut t = close.clone();
            t.merge_by(&[Row { hops: 2, ..newer }], rule);
            assert_eq!(t.rows()[0].hops, 3, "{rule:?}");
        }
    }

    #[test]
    fn k1_a_table_lacks_what_no_row_received_matches_at_the_same_time_or_later() {
        let mut mine = Table::new();
        mine.discover(row(Color::Green, 0.5, 0.5, 5));
        mine.discover(row(Color::Black, 2.0, 2.0, 7));
        let mut covered = Vec::new();
        let (g, b) = (row(Color::Green, 0.51, 0.5, 5), row(Color::Black, 2.0, 2.01, 7));
        assert!(!mine.lacks(&[g, b], &mut covered), "both rows, as new as ours");
        assert!(!mine.lacks(&[b, Row { time: 9, ..g }, row(Color::Green, 2.5, 0.5, 1)], &mut covered), "newer, more");
        assert!(mine.lacks(&[g], &mut covered), "the black row is missing");
        assert!(mine.lacks(&[g, Row { time: 6, ..b }], &mut covered), "the black row is older");
        assert!(mine.lacks(&[], &mut covered));
        assert!(mine.lacks(&[g, g], &mut covered), "one row received twice covers one row of ours");
        assert!(!Table::new().lacks(&[], &mut covered), "an empty table lacks nothing");
    }

    #[test]
    fn m3_older_or_equal_time_does_not_replace() {
        let mut mine = Table::new();
        mine.discover(row(Color::Green, 0.5, 0.5, 5));
        mine.join(0, 6);
        let mut stale = row(Color::Green, 0.5, 0.5, 6);
        stale.deployed = 0;
        assert!(!mine.merge(&[stale]).changed());
        assert_eq!(mine.rows()[0].deployed, 1);
    }

    #[test]
    fn m3_hops_grow_along_a_relay_chain() {
        let mut a = Table::new();
        a.discover(row(Color::Black, 1.0, 1.0, 0));
        let mut b = Table::new();
        b.merge(a.rows());
        let mut c = Table::new();
        c.merge(b.rows());
        assert_eq!((b.rows()[0].hops, c.rows()[0].hops), (1, 2));
    }

    #[test]
    fn the_square_limit_is_where_the_root_reaches_the_radius() {
        assert!(MATCH_SQUARE_LIMIT.sqrt() >= MATCH_RADIUS_M);
        assert!(MATCH_SQUARE_LIMIT.next_down().sqrt() < MATCH_RADIUS_M);
        // So the square decides as the root would, for every square; here around the limit, at
        // the extremes and for points at distances about the radius in every direction.
        let mut squares = vec![0.0, f64::MIN_POSITIVE, 1e-300, 1.0, f64::MAX, f64::INFINITY, f64::NAN];
        let mut s = MATCH_SQUARE_LIMIT;
        for _ in 0..64 {
            s = s.next_down();
        }
        for _ in 0..128 {
            squares.push(s);
            s = s.next_up();
        }
        for s in squares {
            assert_eq!(within_match(s), s.sqrt() < MATCH_RADIUS_M, "square {s:e}");
        }
        let r = row(Color::Green, 1.0, 1.0, 0);
        let c = r.center();
        let mut rng = crate::rng::Rng::stream(7, 0, 0);
        for k in 0..20_000 {
            let a = rng.range(0.0, std::f64::consts::TAU);
            let d = MATCH_RADIUS_M * (1.0 + rng.range(-1.0, 1.0) * [1e-6, 1e-10, 1e-14, 1e-16][k % 4]);
            let p = [c[0] + d * a.cos(), c[1] + d * a.sin()];
            assert_eq!(r.same_spot(Color::Green, p), r.distance_to(p) < MATCH_RADIUS_M, "point {p:?}");
        }
    }

    #[test]
    fn same_spot_edge_cases() {
        let r = row(Color::Green, 1.0, 1.0, 0);
        assert!(r.same_spot(Color::Green, [1.0 + MATCH_RADIUS_M * 0.99, 1.0]));
        assert!(!r.same_spot(Color::Green, [1.0 + MATCH_RADIUS_M * 1.01, 1.0]));
        assert!(r.same_spot(Color::Green, [1.0, 1.0 - MATCH_RADIUS_M * 0.99]));
        assert!(!r.same_spot(Color::Green, [1.0, 1.0 - MATCH_RADIUS_M * 1.01]));
        // Within the radius along each axis, beyond it along the diagonal: not the same.
        assert!(!r.same_spot(Color::Green, [1.0 + MATCH_RADIUS_M * 0.8, 1.0 + MATCH_RADIUS_M * 0.8]));
        assert!(r.same_spot(Color::Green, [1.0 + MATCH_RADIUS_M * 0.7, 1.0 - MATCH_RADIUS_M * 0.7]));
        assert!(!r.same_spot(Color::Black, [1.0, 1.0]), "color must match");
        // Two adjacent 30 cm spots (touching) are a side apart: never confused.
        assert!(!r.same_spot(Color::Green, [1.3, 1.0]));
        // Estimates off by 2 cm each way still match.
        assert!(r.same_spot(Color::Green, [1.02, 0.98]));
    }

    #[test]
    fn covers_uses_the_side_implied_by_capacity() {
        let r = row(Color::Green, 1.0, 1.0, 0);
        assert!(r.covers([1.14, 0.86], 0.0));
        assert!(!r.covers([1.2, 1.0], 0.0));
        assert!(r.covers([1.16, 1.0], 0.02));
    }

    #[test]
    fn wire_round_trip() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 0.123, 2.5, 1));
        t.discover(row(Color::Black, 2.0, 0.75, 300));
        t.join(1, 301);
        let bytes = t.encode();
        assert_eq!(decode(&bytes).expect("decodes"), t.rows());
        assert!(bytes.len() < 2 + 2 * 32, "compact: {} bytes", bytes.len());
        assert_eq!(decode(&Table::new().encode()).expect("empty"), vec![]);
    }

    #[test]
    fn wire_rejects_garbage() {
        assert_eq!(decode(&[]), Err(WireError::Short));
        assert_eq!(decode(&[WIRE_MAGIC, WIRE_VERSION]), Err(WireError::Short));
        assert_eq!(decode(&[0x00, 1, 0]), Err(WireError::Magic(0)));
        assert_eq!(decode(&[WIRE_MAGIC, 9, 0]), Err(WireError::Version(9)), "version 1 tables are refused too");
        assert_eq!(decode(&[WIRE_MAGIC, WIRE_VERSION, 2, 0]), Err(WireError::ClaimTag(2)));
        assert!(matches!(decode(&[WIRE_MAGIC, WIRE_VERSION, 0, 0xff, 0xff, 0xff]), Err(WireError::Decode(_))));
        // A claim on a row the table does not have.
        let mut one = Table::new();
        one.discover(row(Color::Green, 1.0, 1.0, 1));
        let mut buf = Vec::new();
        one.encode_into(&mut buf, Some(Claim { row: 1, since: 4 }));
        assert_eq!(decode(&buf), Err(WireError::BadClaim(1)));
        one.encode_into(&mut buf, Some(Claim { row: 0, since: 4 }));
        assert_eq!(decode_into(&buf, &mut Vec::new()), Ok(Some(Claim { row: 0, since: 4 })));
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 1));
        let mut bytes = t.encode();
        bytes.push(0);
        assert_eq!(decode(&bytes), Err(WireError::Trailing(1)));
        // A color code of 7.
        let mut bad = t.encode();
        let last = bad.len() - 1;
        bad[last] = 7;
        assert!(matches!(decode(&bad), Err(WireError::BadRow { row: 0, .. })));
        // A length prefix claiming a huge number of rows.
        let mut huge = vec![WIRE_MAGIC, WIRE_VERSION, 0, 0xfc];
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode(&huge).is_err());
    }

    /// What [`Table::find`] must answer: the first row of which `same_spot` holds.
    fn find_by_scan(rows: &[Row], color: Color, center: [f64; 2]) -> Option<usize> {
        rows.iter().position(|r| r.same_spot(color, center))
    }

    /// PAPER M3 as the module docs state it, over a plain vector searched row by row: the
    /// reference that [`Table::merge_by`] (through [`Table::find`]'s layout) must equal.
    fn merge_by_scan(rows: &mut Vec<Row>, received: &[Row], rule: HopRule) -> MergeOutcome {
        let mut out = MergeOutcome::default();
        for r in received {
            match find_by_scan(rows, r.color, r.center()) {
                Some(i) if r.time > rows[i].time => {
                    let hops = match rule {
                        HopRule::Received => r.hops.saturating_add(1),
                        HopRule::Smaller => rows[i].hops.min(r.hops.saturating_add(1)),
                    };
                    rows[i] = Row { hops, ..*r };
                    out.replaced += 1;
                }
                Some(_) => {}
                None if rows.len() < MAX_ROWS => {
                    rows.push(Row { hops: r.hops.saturating_add(1), ..*r });
                    out.added += 1;
                }
                None => {}
            }
        }
        out
    }

    /// Centres crowded into a small square, a few of them exactly the radius apart along an
    /// axis, so that a search meets several rows near on both axes, rows that match and rows
    /// just beyond, and (after replacements move centres) two rows matching one point.
    fn crowded_row() -> impl proptest::strategy::Strategy<Value = Row> {
        use proptest::prelude::*;
        // And the centres a search of exact centres must tell apart from the numbers they equal
        // or never match: -0 beside 0, and not a number.
        let coordinate = prop_oneof![
            8 => 0.0f32..0.6,
            4 => (0u8..5).prop_map(|k| (f64::from(k) * MATCH_RADIUS_M) as f32),
            4 => (0u8..5).prop_map(|k| f64::from(k) * MATCH_RADIUS_M).prop_map(|v| (v as f32).next_up()),
            1 => Just(-0.0f32),
            1 => Just(f32::NAN),
        ];
        // Strips a whole round of buckets apart share their buckets; some rows are there, and
        // some left of zero.
        let shift = prop_oneof![Just(0.0), Just(BUCKETS as f64 * STRIP_M), Just(-3.0 * STRIP_M)];
        (coordinate.clone(), shift, coordinate, any::<bool>(), 0u64..20, 0u16..6).prop_map(
            |(x, shift, y, green, time, hops)| {
                let color = if green { Color::Green } else { Color::Black };
                let x = (f64::from(x) + shift) as f32;
                Row { hops, ..Row::discovered(color, [f64::from(x), f64::from(y)], 3, time) }
            },
        )
    }

    #[test]
    fn find_is_the_first_matching_row_through_every_change_and_a_serde_round_trip() {
        let mut t = Table::new();
        // More than eight rows of one colour, so that the search crosses its blocks.
        for k in 0..40u32 {
            t.discover(row(
                if k % 3 == 0 { Color::Black } else { Color::Green },
                0.2 * f64::from(k % 7),
                0.2 * f64::from(k / 7),
                k.into(),
            ));
        }
        let check = |t: &Table| {
            for k in 0..200 {
                let p = [0.013 * f64::from(k), 0.0071 * f64::from(k)];
                for color in [Color::Green, Color::Black] {
                    assert_eq!(t.find(color, p), find_by_scan(t.rows(), color, p), "{color:?} at {p:?}");
                }
            }
        };
        check(&t);
        // A replacement moves a centre: the search follows it.
        let mut moved = t.rows()[20];
        (moved.x_m, moved.time) = (moved.x_m + 0.1, 99);
        assert_eq!(t.merge(&[moved]).replaced, 1);
        assert_eq!(t.find(moved.color, moved.center()), Some(20));
        check(&t);
        // Replacements can walk a row's centre far from where it was first filed, a little less
        // than the radius at a time.
        for step in 1..=12u32 {
            (moved.x_m, moved.time) = (moved.x_m + 0.14, 99 + u64::from(step));
            assert_eq!(t.merge(&[moved]), MergeOutcome { added: 0, replaced: 1 }, "step {step}");
        }
        assert_eq!(t.find(moved.color, moved.center()), Some(20));
        check(&t);
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&t, config).expect("serializes");
        let (back, _): (Table, usize) = bincode::serde::decode_from_slice(&bytes, config).expect("deserializes");
        assert_eq!(back, t);
        assert_ne!(back, Table::new(), "tables are equal by their rows");
        check(&back);
        assert_eq!(t.find(Color::Green, [f64::NAN, 0.0]), None);
        assert_eq!(t.find(Color::Green, [f64::INFINITY, 0.0]), None);
    }

    /// Every row with a centre that is a number is found by that centre bit for bit, in one
    /// look, with the answer the search gives for it, through appends, moves, growth and a
    /// serde round trip; other points (near a centre, -0 for 0, not numbers) are left to the
    /// search.
    #[test]
    fn every_centre_is_found_bit_for_bit_with_the_searchs_answer() {
        let check = |t: &Table| {
            let mut filed = 0;
            for (i, r) in t.rows().iter().enumerate() {
                let key = exact_key(r.color, r.center());
                if !(r.x_m.is_finite() && r.y_m.is_finite()) {
                    assert_eq!(key, None, "row {i}");
                    continue;
                }
                filed += 1;
                let answer = t.exact.get(&t.rows, key.expect("a key"));
                assert_eq!(answer, t.search(r.color, r.center()).0, "row {i}");
                assert!(answer.is_some_and(|a| a <= i), "row {i}: itself or a row before it");
                let near = [f64::from(r.x_m.next_up()), f64::from(r.y_m)];
                assert_eq!(exact_key(r.color, near).and_then(|k| t.exact.get(&t.rows, k)), None, "near row {i}");
            }
            assert!(t.exact.slots.len() >= 2 * filed, "half full at most");
            let keys: std::collections::HashSet<_> =
                t.rows().iter().filter_map(|r| exact_key(r.color, r.center())).collect();
            assert_eq!(t.exact.slots.iter().filter(|&&s| s != EMPTY).count(), keys.len(), "each centre filed once");
            filed
        };
        let mut t = Table::new();
        // Rows a little more than the radius apart along x: a row's centre moved onto another's
        // spot makes the earlier row the answer for the later one's centre.
        for k in 0..30u32 {
            t.discover(row(Color::Green, 0.2 * f64::from(k), 0.5, 1));
        }
        t.discover(row(Color::Black, 0.2, 0.5, 1));
        t.discover(row(Color::Green, f64::NAN, 0.5, 1));
        t.discover(row(Color::Green, -0.0, 1.5, 1));
        assert_eq!(check(&t), 32, "grown from 16 slots to 64");
        assert_eq!(t.find(Color::Green, [0.0, 1.5]), Some(32), "0 is -0 to the search");
        assert_eq!(exact_key(Color::Green, [0.0, 1.5]).and_then(|k| t.exact.get(&t.rows, k)), None);
        assert_eq!(exact_key(Color::Green, [0.1, 0.5]), None, "0.1 is not an f32");
        // Row 5 walks round row 4 to just above row 3, then row 3 moves up to it: two rows of
        // one spot, and the answer for row 5's centre is row 3.
        let mut time = 1;
        let mut walk = |t: &mut Table, i: usize, x: f32, y: f32| {
            time += 1;
            let r = Row { x_m: x, y_m: y, time, ..t.rows()[i] };
            assert_eq!(t.merge(&[r]).replaced, 1);
            assert_eq!((t.rows()[i].x_m, t.rows()[i].y_m), (x, y), "row {i} moved");
            check(t);
        };
        for (x, y) in [(1.0, 0.64), (0.87, 0.64), (0.74, 0.64), (0.62, 0.68)] {
            walk(&mut t, 5, x, y);
        }
        assert_eq!(t.find(Color::Green, t.rows()[5].center()), Some(5));
        walk(&mut t, 3, 0.6, 0.6);
        assert_eq!(t.find(Color::Green, t.rows()[5].center()), Some(3), "the first row that matches");
        assert_eq!(t.exact.get(&t.rows, key_of(&t.rows()[5])), Some(3));
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&t, config).expect("serializes");
        let (back, _): (Table, usize) = bincode::serde::decode_from_slice(&bytes, config).expect("deserializes");
        check(&back);
        let mut reserved = Table::new();
        reserved.reserve(100);
        assert_eq!(reserved.exact.slots.len(), 256);
        reserved.merge(t.rows());
        check(&reserved);
        assert_eq!(reserved.exact.slots.len(), 256, "room reserved: filed in place");
        reserved.reserve(200);
        check(&reserved);
        assert_eq!(reserved.exact.slots.len(), 512, "more room: filed again");
        // Room reserved is room kept: filling it, or asking for it again, moves nothing.
        let mut t = Table::new();
        t.reserve(64);
        let at = t.exact.slots.as_ptr();
        // (Checked at every step: memory freed by one move could be taken again by the next.)
        for k in 0..64u32 {
            t.discover(row(Color::Green, 0.5 * f64::from(k % 8), 0.5 * f64::from(k / 8), 1));
            assert_eq!(t.exact.slots.as_ptr(), at, "the slots reserved for 64 rows hold row {k}");
            t.reserve(64);
            assert_eq!(t.exact.slots.as_ptr(), at, "asked for again with {} rows", k + 1);
        }
        assert_eq!((t.len(), t.exact.slots.len()), (64, 128));
        check(&t);
    }

    /// A look-up by centre reads the row of a hit only, and few slots: 200 centres of a real
    /// arena's spots (a grid of them) in a table of 512 slots.
    #[test]
    fn a_centre_is_looked_up_in_about_one_slot_and_one_row() {
        let mut t = Table::new();
        t.reserve(MAX_ROWS);
        for k in 0..200u32 {
            let color = if k % 2 == 0 { Color::Green } else { Color::Black };
            t.discover(row(color, 1.2 * f64::from(k % 15) + 0.6, 1.2 * f64::from(k / 15) + 0.6, 1));
        }
        assert_eq!(t.len(), 200);
        let (mut slots, mut rows) = (0, 0);
        for (i, r) in t.rows().iter().enumerate() {
            let (answer, s, read) = t.exact.probe(&t.rows, key_of(r));
            assert_eq!(answer, Some(i));
            (slots, rows) = (slots + s, rows + read);
        }
        assert_eq!(rows, 200, "only the row of each hit is read");
        assert!((200..2 * 200).contains(&slots), "{slots} slots read for 200 hits");
        // A centre that is not filed: an empty slot soon, no row read.
        let (mut slots, mut rows) = (0, 0);
        for k in 0..200u32 {
            let (answer, s, read) = t.exact.probe(&t.rows, (f32::to_bits(0.3 + 0.001 * k as f32), 7, 0));
            assert_eq!(answer, None);
            (slots, rows) = (slots + s, rows + read);
        }
        assert_eq!(rows, 0, "tags tell other centres apart");
        assert!((200..3 * 200).contains(&slots), "{slots} slots read for 200 misses");
        // Rows with one centre (a table read back may hold them): the centre is filed once.
        let twice: Vec<Row> = t.rows()[..10].iter().chain(&t.rows()[..10]).copied().collect();
        let back = Table::from(Rows { rows: twice });
        assert_eq!(back.exact.slots.iter().filter(|&&s| s != EMPTY).count(), 10);
        for (i, r) in back.rows().iter().enumerate() {
            assert_eq!(back.exact.get(&back.rows, key_of(r)), Some(i % 10), "row {i}: the first with its centre");
        }
    }

    #[test]
    fn a_strip_is_the_floor_of_x_over_its_width() {
        for x in [0.0, -0.0, 0.1, 0.3, 0.299_999, -0.1, -0.3, -0.300_001, 29.9, -1e8, 1e30, -1e30] {
            assert_eq!(strip(x), (x / STRIP_M).floor() as i64, "{x}");
        }
        assert_eq!(strip(f64::NAN), 0);
    }

    #[test]
    fn find_compares_only_the_rows_of_three_strips_and_far_points_with_every_row() {
        // A green row in the middle of each strip from -20 to 99 (strips are 0.3 m wide; the
        // buckets wrap round after 64), and black rows.
        let mut t = Table::new();
        for k in -20..100 {
            t.discover(row(Color::Green, (f64::from(k) + 0.5) * 0.3, 1.0, 1));
            t.discover(row(Color::Black, (f64::from(k) + 0.5) * 0.3, 1.0, 1));
        }
        let len = t.len();
        // A point in strip 10: the buckets of strips 9, 10 and 11, which strips 73, 74 and 75
        // share. Strip 9's two rows are compared, then strip 10's matches, and strip 11's bucket
        // holds only later rows.
        let p = [10.5 * 0.3, 1.0];
        assert_eq!(t.search(Color::Green, p), (Some(2 * 30), 3));
        // Nothing there: every row of the three buckets is compared, and no other.
        assert_eq!(t.search(Color::Green, [10.5 * 0.3, 5.0]), (None, 6));
        assert_eq!(t.search(Color::Black, [-18.5 * 0.3, 5.0]), (None, 6));
        // Far out, row by row (the rounding of a strip could no longer be trusted).
        assert_eq!(t.search(Color::Green, [FAR_M, 1.0]), (None, len));
        assert_eq!(t.search(Color::Green, [-FAR_M, 1.0]), (None, len));
        assert_eq!(t.search(Color::Green, [f64::NAN, 1.0]), (None, len));
        // Just inside: three buckets, of one or two green rows each.
        assert!((3..=6).contains(&t.search(Color::Green, [FAR_M.next_down(), 1.0]).1));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
        #[test]
        fn merge_and_find_equal_the_row_by_row_search(
            tables in proptest::collection::vec(proptest::collection::vec(crowded_row(), 0..24), 1..6),
            queries in proptest::collection::vec(crowded_row(), 0..16),
            smaller in proptest::prelude::any::<bool>(),
        ) {
            let rule = if smaller { HopRule::Smaller } else { HopRule::Received };
            let (mut t, mut reference) = (Table::new(), Vec::new());
            // Bit for bit (a row whose centre is not a number is not equal to itself).
            let bytes = |rows: &[Row]| {
                let mut out = Vec::new();
                encode_rows(rows, None, &mut out);
                out
            };
            for received in &tables {
                proptest::prop_assert_eq!(t.merge_by(received, rule), merge_by_scan(&mut reference, received, rule));
                proptest::prop_assert_eq!(bytes(t.rows()), bytes(&reference));
            }
            for q in queries.iter().chain(&reference) {
                proptest::prop_assert_eq!(t.find(q.color, q.center()), find_by_scan(&reference, q.color, q.center()));
            }
        }
    }

    /// How the rows were decoded before [`Wire`], through bincode's own decoder (serde for the
    /// rows): the reference the hand-written reader must agree with.
    fn decode_by_bincode(bytes: &[u8], out: &mut Vec<Row>) -> Result<Option<Claim>, WireError> {
        let [magic, version, tag, body @ ..] = bytes else {
            return Err(WireError::Short);
        };
        if *magic != WIRE_MAGIC {
            return Err(WireError::Magic(*magic));
        }
        if *version != WIRE_VERSION {
            return Err(WireError::Version(*version));
        }
        let config = bincode::config::standard();
        let decode_err = |e: bincode::error::DecodeError| WireError::Decode(e.to_string());
        let mut used = 0;
        let claim = match tag {
            0 => None,
            1 => {
                let (row, n): (u16, usize) = bincode::decode_from_slice(body, config).map_err(decode_err)?;
                let rest = body.get(n..).unwrap_or_default();
                let (since, m): (u64, usize) = bincode::decode_from_slice(rest, config).map_err(decode_err)?;
                used = n + m;
                Some(Claim { row, since })
            }
            t => return Err(WireError::ClaimTag(*t)),
        };
        let rest = body.get(used..).unwrap_or_default();
        let (len, n): (u64, usize) = bincode::decode_from_slice(rest, config).map_err(decode_err)?;
        used += n;
        // Checked before anything is read, so a hostile length costs nothing.
        if len > MAX_ROWS as u64 {
            return Err(WireError::TooManyRows(usize::try_from(len).unwrap_or(usize::MAX)));
        }
        for row in 0..len as usize {
            let rest = body.get(used..).unwrap_or_default();
            let (w, n): (WireRow, usize) = bincode::serde::decode_from_slice(rest, config).map_err(decode_err)?;
            used += n;
            out.push(w.checked(row)?);
        }
        if used != body.len() {
            return Err(WireError::Trailing(body.len() - used));
        }
        if let Some(c) = claim
            && usize::from(c.row) >= out.len()
        {
            return Err(WireError::BadClaim(c.row));
        }
        Ok(claim)
    }

    /// Both decoders on `bytes`: the same rows and claim, or errors of the same kind (bincode's
    /// messages are its own).
    fn agree(bytes: &[u8]) -> Result<(), String> {
        let (mut ours, mut theirs) = (Vec::new(), Vec::new());
        let (a, b) = (decode_into(bytes, &mut ours), decode_by_bincode(bytes, &mut theirs));
        let same = match (&a, &b) {
            (Ok(x), Ok(y)) => x == y && ours == theirs,
            (Err(WireError::Decode(_)), Err(WireError::Decode(_))) => true,
            (Err(x), Err(y)) => x == y,
            _ => false,
        };
        if same { Ok(()) } else { Err(format!("{bytes:02x?}: ours {a:?} {ours:?}, bincode's {b:?} {theirs:?}")) }
    }

    /// Pieces of the wire's grammar, each in every form it can take and some it must not: a
    /// varint of each width (tags 251-253), the refused tags 254 and 255, bools 0-2, float bytes.
    fn wire_piece() -> impl proptest::strategy::Strategy<Value = Vec<u8>> {
        use proptest::prelude::*;
        prop_oneof![
            4 => (0u8..=250).prop_map(|b| vec![b]),
            2 => any::<u16>().prop_map(|v| [vec![251], v.to_le_bytes().to_vec()].concat()),
            1 => any::<u32>().prop_map(|v| [vec![252], v.to_le_bytes().to_vec()].concat()),
            1 => any::<u64>().prop_map(|v| [vec![253], v.to_le_bytes().to_vec()].concat()),
            1 => Just(vec![254; 17]),
            1 => Just(vec![255]),
            1 => (0u8..3).prop_map(|b| vec![b]),
            2 => (0.0f32..3.0).prop_map(|f| f.to_le_bytes().to_vec()),
            1 => Just(f32::NAN.to_le_bytes().to_vec()),
        ]
    }

    /// `Wire::common_row` reads every row of its shape in one piece (19 or 21 bytes, leaving the
    /// rest) and leaves every other row to the field-by-field reader, reading nothing.
    #[test]
    fn the_common_row_is_read_in_one_piece_and_every_other_row_is_left() {
        // The row's bytes (past the header, the claim's tag and the row count) and one more;
        // what `common_row` read, and how many bytes it left.
        let one = |r: Row| {
            let mut bytes = Vec::new();
            encode_rows(&[r], None, &mut bytes);
            let mut row = bytes[4..].to_vec();
            row.push(0xaa);
            let mut wire = Wire { bytes: &row };
            let read = wire.common_row();
            (read, row.len(), wire.bytes.len())
        };
        let base = Row { occupied: true, ..row(Color::Green, 1.0, 2.0, 250) };
        for (r, len) in [
            (base, 19),
            (Row { occupied: false, color: Color::Black, ..base }, 19),
            (Row { time: 0, ..base }, 19),
            (Row { time: 251, ..base }, 21),
            (Row { time: 65_535, capacity: 127, deployed: 127, needed: 127, hops: 127, ..base }, 21),
        ] {
            let (read, bytes, left) = one(r);
            assert_eq!((read, bytes), (Some(r), len + 1), "{r:?} read in one piece");
            assert_eq!(left, 1, "{r:?}: its {len} bytes taken, the next left");
        }
        for r in [
            Row { time: 65_536, ..base },
            Row { capacity: 128, needed: 128, ..base },
            Row { deployed: 128, ..base },
            Row { hops: 300, ..base },
            Row { deployed: 65, capacity: 3, ..base },
        ] {
            let (read, bytes, left) = one(r);
            assert_eq!((read, left), (None, bytes), "{r:?}: not of the common shape (or not plausible): nothing read");
        }
    }

    /// `Wire::common_rows` reads rows of the common shape until `most` or the first that is
    /// not, and says how many; a table's count is kept, so a whole row of the common shape past
    /// it is refused as trailing bytes.
    #[test]
    fn common_rows_stop_at_their_count_and_at_the_first_other_row() {
        let base = row(Color::Green, 1.0, 2.0, 300);
        let rows = [base, Row { time: 7, ..base }, Row { time: 70_000, ..base }, base];
        let mut bytes = Vec::new();
        encode_rows(&rows, None, &mut bytes);
        let body = &bytes[4..];
        for most in 0..4 {
            let (mut wire, mut out) = (Wire { bytes: body }, Vec::new());
            let n = wire.common_rows(&mut out, most);
            // The third row's time takes four bytes: not the common shape.
            assert_eq!((n, out.as_slice()), (most.min(2), &rows[..most.min(2)]), "at most {most}");
            assert_eq!(wire.bytes.len(), body.len() - [0, 21, 40, 40][most], "at most {most}");
        }
        // Three rows said, four there: the fourth is trailing.
        let mut short = bytes.clone();
        short[3] = 3;
        assert!(matches!(decode(&short), Err(WireError::Trailing(21))), "{:?}", decode(&short));
        assert_eq!(decode(&bytes).ok().as_deref(), Some(&rows[..]));
        // And after a row read field by field: two rows said, three there.
        let mut after = Vec::new();
        encode_rows(&rows[2..], None, &mut after);
        after.extend_from_slice(&bytes[4..4 + 21]);
        assert!(matches!(decode(&after), Err(WireError::Trailing(21))), "{:?}", decode(&after));
        after[3] = 3;
        assert_eq!(decode(&after).ok().as_deref(), Some(&[rows[2], rows[3], rows[0]][..]));
    }

    #[test]
    fn a_shared_decoding_is_decode_into_once_and_reset_keeps_its_buffer() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        t.discover(row(Color::Black, 2.0, 0.5, 70_000));
        let mut first = Vec::new();
        t.encode_into(&mut first, Some(Claim { row: 1, since: 9 }));
        t.discover(row(Color::Green, 0.5, 2.5, 300));
        let second = t.encode();
        let bad = first[..first.len() - 1].to_vec();
        let mut d = Decoding::new();
        let mut buffer = None;
        for bytes in [&first, &second, &bad, &first] {
            assert!(!d.is_done(), "nothing decoded after a reset");
            let mut own = Vec::new();
            let alone = decode_into(bytes, &mut own).ok();
            let Received { claim, rows, since } = d.get(bytes, None);
            assert_eq!((claim, rows, since), (alone, own.as_slice(), None), "{bytes:02x?}");
            assert!(d.is_done());
            // Read again: the same rows, not decoded again.
            assert_eq!(d.get(bytes, None).rows.as_ptr(), rows.as_ptr());
            assert_eq!(*buffer.get_or_insert(rows.as_ptr()), rows.as_ptr(), "one buffer throughout");
            d.reset();
        }
    }

    /// Debug builds catch a decoding read with bytes other than those it decoded.
    #[cfg(debug_assertions)]
    #[test]
    #[should_panic(expected = "a decoding read with other bytes than it decoded")]
    fn a_shared_decoding_read_with_other_bytes_fails_in_debug_builds() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        let d = Decoding::new();
        d.get(&t.encode(), None);
        t.discover(row(Color::Green, 2.0, 1.0, 5));
        d.get(&t.encode(), None);
    }

    #[test]
    fn the_wire_reader_agrees_with_bincode_on_each_edge() {
        let mut t = Table::new();
        t.discover(row(Color::Green, 1.0, 1.0, 5));
        t.discover(row(Color::Black, 2.0, 0.5, 70_000));
        // A row of each length [`Wire::row_common`] reads (the time in one byte, in three).
        t.discover(row(Color::Black, 0.5, 2.0, 300));
        t.discover(row(Color::Green, 0.25, 2.0, 250));
        let mut good = Vec::new();
        t.encode_into(&mut good, Some(Claim { row: 1, since: 1 << 40 }));
        agree(&good).expect("a table we encode");
        // Every prefix, every byte changed to each of the tags and to 2, one byte more.
        for n in 0..good.len() {
            agree(&good[..n]).expect("a prefix");
            for b in [0, 1, 2, 250, 251, 252, 253, 254, 255] {
                let mut bad = good.clone();
                bad[n] = b;
                agree(&bad).expect("one byte changed");
            }
        }
        agree(&[good.as_slice(), &[0]].concat()).expect("a trailing byte");
    }

    /// The wire encoding as it is defined: the claim's integers, then the `Vec<WireRow>`, each
    /// through bincode (the reference [`encode_rows`] is tested against).
    fn encode_by_bincode(rows: &[Row], claim: Option<Claim>) -> Vec<u8> {
        let config = bincode::config::standard();
        let mut out = vec![WIRE_MAGIC, WIRE_VERSION, u8::from(claim.is_some())];
        if let Some(c) = claim {
            out.extend(bincode::encode_to_vec(c.row, config).expect("encodes"));
            out.extend(bincode::encode_to_vec(c.since, config).expect("encodes"));
        }
        let wire: Vec<WireRow> = rows.iter().map(WireRow::from).collect();
        out.extend(bincode::serde::encode_to_vec(&wire, config).expect("encodes"));
        out
    }

    /// An integer of each varint width, with the edges between widths (250/251, 2^16-1/2^16,
    /// 2^32-1/2^32) as likely as the rest.
    fn varint_value() -> impl proptest::strategy::Strategy<Value = u64> {
        use proptest::prelude::*;
        prop_oneof![
            0u64..251,
            251u64..=0xffff,
            0x1_0000u64..=0xffff_ffff,
            0x1_0000_0000u64..=u64::MAX,
            proptest::sample::select(vec![250, 251, 0xffff, 0x1_0000, 0xffff_ffff, 0x1_0000_0000, u64::MAX]),
        ]
    }

    /// A row with any bits in its floats and integers of every width.
    fn any_row() -> impl proptest::strategy::Strategy<Value = Row> {
        use proptest::prelude::*;
        let small = || varint_value().prop_map(|v| v as u16);
        (
            (any::<bool>(), any::<u32>(), any::<u32>(), any::<u32>(), any::<bool>()),
            (small(), small(), small(), small(), varint_value()),
        )
            .prop_map(|((occupied, x, y, z, green), (capacity, deployed, needed, hops, time))| Row {
                occupied,
                x_m: f32::from_bits(x),
                y_m: f32::from_bits(y),
                z_m: f32::from_bits(z),
                capacity,
                deployed,
                needed,
                hops,
                time,
                color: if green { Color::Green } else { Color::Black },
            })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(5000))]
        #[test]
        fn the_wire_reader_agrees_with_bincode(
            claim in 0u8..3,
            rows in 0u8..4,
            pieces in proptest::collection::vec(wire_piece(), 0..48),
        ) {
            let bytes = [vec![WIRE_MAGIC, WIRE_VERSION, claim, rows], pieces.concat()].concat();
            proptest::prop_assert_eq!(agree(&bytes), Ok(()));
        }

        #[test]
        fn the_writer_writes_what_bincode_writes(
            rows in proptest::collection::vec(any_row(), 0..24),
            claim in proptest::option::of((varint_value(), varint_value())),
        ) {
            let claim = claim.map(|(row, since)| Claim { row: row as u16, since });
            let mut ours = vec![9; 3];
            encode_rows(&rows, claim, &mut ours);
            proptest::prop_assert_eq!(ours, encode_by_bincode(&rows, claim));
        }

        #[test]
        fn decode_never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..512)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn decode_never_panics_on_valid_prefix(tail in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..512)) {
            let mut bytes = vec![WIRE_MAGIC, WIRE_VERSION, (tail.len() % 2) as u8];
            bytes.extend(tail);
            let _ = decode(&bytes);
        }

        #[test]
        fn round_trip_any_table(rows in proptest::collection::vec((0.0f32..3.0, 0.0f32..3.0, 0u16..10, 0u64..100_000, proptest::prelude::any::<bool>()), 0..40)) {
            let mut t = Table::new();
            for (x, y, dep, time, green) in rows {
                let color = if green { Color::Green } else { Color::Black };
                let mut r = Row::discovered(color, [f64::from(x), f64::from(y)], 3, time);
                r.deployed = dep.min(12);
                t.push(r);
            }
            proptest::prop_assert_eq!(decode(&t.encode()).expect("round trip"), t.rows().to_vec());
            if !t.is_empty() {
                let claim = Claim { row: (t.len() - 1) as u16, since: 77 };
                let mut buf = Vec::new();
                t.encode_into(&mut buf, Some(claim));
                let mut rows = Vec::new();
                proptest::prop_assert_eq!(decode_into(&buf, &mut rows), Ok(Some(claim)));
                proptest::prop_assert_eq!(rows, t.rows().to_vec());
            }
        }
    }
}
