//! The radio medium: who hears whom (`docs/design.md` "Radio medium").
//!
//! Messages are opaque bytes here. A message is delivered to every live receiver within the
//! *sender's* range (per role; stations have their own): a receiver does not hear farther
//! because it is a station (PAPER X4). The one exception is a receiver with a receive range of
//! its own, which hears any sender that close: only PAPER K1's "omniscient" station has one,
//! named as such in the scenario (`stations[].omniscient`). Unless an obstacle occludes the
//! line (optional) or the seeded loss draw drops it (optional).
//! Oversized payloads are dropped and counted. Deliveries are made in sender order, so every
//! inbox lists its messages in ascending agent index. Neighbour search uses a uniform grid, not
//! all pairs; the few receivers with a receive range are checked one by one.

use serde::{Deserialize, Serialize};

use crate::geometry::{Grid, Rect, Vec2};
use crate::rng::Rng;

/// A digest of the bytes: four lanes, each taking every fourth little-endian word of the bytes
/// by the multiply-rotate step of rustc's FxHash, folded into one by the same step, then the
/// words of a tail shorter than four words (the last padded with zeros). Deterministic on every
/// platform, and each step a bijection of the state for a given word and of the word for a
/// given state, so two messages of one length that differ in a single word never collide.
/// The world takes it of every message once, as the message goes out, and every receiver reads
/// it with the message ([`crate::world::MsgRef`]; in an agent process, from the frame): by it a
/// receiver tells a table it has merged before (`controller::LastHeard`). Each receiver hashing
/// each table it heard was most of an in-process tick at 100 workers byte by byte (FNV-1a), a
/// fifth with one lane of words, a sixth with four.
pub fn digest(bytes: &[u8]) -> u64 {
    const K: u64 = 0xf135_7aea_2e62_a9c5;
    let step = |h: u64, w: u64| (h.rotate_left(26) ^ w).wrapping_mul(K);
    let word = |c: &[u8]| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
    let mut lanes: [u64; 4] =
        [0x243f_6a88_85a3_08d3, 0x1319_8a2e_0370_7344, 0xa409_3822_299f_31d0, 0x082e_fa98_ec4e_6c89];
    let mut blocks = bytes.chunks_exact(32);
    for b in blocks.by_ref() {
        for (k, lane) in lanes.iter_mut().enumerate() {
            *lane = step(*lane, word(&b[8 * k..8 * k + 8]));
        }
    }
    let mut h = lanes[1..].iter().fold(lanes[0], |h, &l| step(h, l));
    let mut words = blocks.remainder().chunks_exact(8);
    h = words.by_ref().fold(h, |h, w| step(h, word(w)));
    let tail = words.remainder();
    if !tail.is_empty() {
        let mut last = [0u8; 8];
        last[..tail.len()].copy_from_slice(tail);
        h = step(h, u64::from_le_bytes(last));
    }
    h
}

/// Counters of everything the medium did, for the result JSON.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RadioCounters {
    /// Messages handed to the medium by live senders.
    pub broadcasts: u64,
    /// (message, receiver) pairs delivered.
    pub deliveries: u64,
    /// Receivers in range that lost the message to the loss draw.
    pub lost: u64,
    /// Receivers in range hidden behind an obstacle.
    pub occluded: u64,
    /// Messages refused whole for exceeding `max_payload_bytes`.
    pub oversized: u64,
    /// Messages refused for not decoding or claiming another sender (counted by the receiver side).
    pub dropped_invalid: u64,
    /// Payload bytes handed to the medium.
    pub bytes: u64,
    /// Payload bytes delivered, summed over receivers.
    pub bytes_delivered: u64,
}

impl RadioCounters {
    /// Everything that did not arrive where it could have: lost + occluded + oversized + invalid.
    pub fn dropped(&self) -> u64 {
        self.lost + self.occluded + self.oversized + self.dropped_invalid
    }
}

/// One transmitter position this tick.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub pos: Vec2,
    pub alive: bool,
    /// A receiver that hears any sender this close, whatever the sender's range (0: none; only
    /// an omniscient station has one, PAPER K1).
    pub rx_range_m: f64,
}

/// One message offered to the medium.
#[derive(Debug, Clone, Copy)]
pub struct Offer {
    /// Index of the sending node.
    pub from: u32,
    pub range_m: f64,
    pub len: usize,
}

/// Medium settings, from the scenario's `[radio]`.
#[derive(Debug, Clone)]
pub struct MediumConfig {
    pub occlusion: bool,
    pub loss_probability: f64,
    pub max_payload_bytes: usize,
}

/// The medium with its scratch space (kept between ticks: steady state does not allocate).
#[derive(Debug, Clone)]
pub struct Medium {
    config: MediumConfig,
    grid: Grid,
    rng: Rng,
    candidates: Vec<u32>,
    /// The live receivers with a receive range of their own, this tick.
    wide: Vec<u32>,
    /// The same receivers filed by place, in cells as wide as the widest receive range of the
    /// run (`wide_reach`), so that a sender meets only those near enough to hear it: every
    /// one of them was a candidate of every message (the chain of stations at a hundred
    /// workers, eleven stations, made routing an eighth of an in-process tick).
    wide_grid: Grid,
    wide_reach: f64,
    bounds: Rect,
    pub counters: RadioCounters,
}

impl Medium {
    /// `cell_m` should be about the smallest common range.
    pub fn new(config: MediumConfig, bounds: Rect, cell_m: f64, rng: Rng) -> Self {
        Self {
            config,
            grid: Grid::new(bounds, cell_m),
            rng,
            candidates: Vec::new(),
            wide: Vec::new(),
            wide_grid: Grid::new(bounds, 1.0),
            wide_reach: 0.0,
            bounds,
            counters: RadioCounters::default(),
        }
    }

    /// Route `offers` (sorted by sender) among `nodes`. For each offer in order, `deliver(offer
    /// index, receiver)` is called for every receiver that hears it, receivers in ascending index.
    /// An offer whose length exceeds the cap is dropped (`deliver` never called for it).
    pub fn route(&mut self, nodes: &[Node], offers: &[Offer], obstacles: &[Rect], mut deliver: impl FnMut(usize, u32)) {
        if offers.is_empty() {
            return;
        }
        self.grid.rebuild(nodes.iter().enumerate().filter(|(_, n)| n.alive).map(|(i, n)| (i as u32, n.pos)));
        // Room for every node as a candidate (and every receiver with a receive range again):
        // made once, so that a crowded tick later on allocates nothing.
        self.candidates.reserve(2 * nodes.len());
        self.wide.reserve(nodes.len());
        self.wide.clear();
        self.wide
            .extend((0..nodes.len() as u32).filter(|&i| nodes[i as usize].alive && nodes[i as usize].rx_range_m > 0.0));
        // The widest receive range of any node, live or not: the same every tick of a run, so
        // the grid is made once.
        let reach = nodes.iter().map(|n| n.rx_range_m).fold(0.0, f64::max);
        if reach > 0.0 && reach != self.wide_reach {
            self.wide_grid = Grid::new(self.bounds, reach);
            self.wide_reach = reach;
        }
        self.wide_grid.rebuild(self.wide.iter().map(|&i| (i, nodes[i as usize].pos)));
        for (k, offer) in offers.iter().enumerate() {
            let sender = nodes[offer.from as usize];
            if !sender.alive {
                continue;
            }
            self.counters.broadcasts += 1;
            self.counters.bytes += offer.len as u64;
            if offer.len > self.config.max_payload_bytes {
                self.counters.oversized += 1;
                continue;
            }
            self.candidates.clear();
            let cands = &mut self.candidates;
            self.grid.for_each_near(sender.pos, offer.range_m, |i| cands.push(i));
            // Every receiver with a range of its own within the widest of them.
            if !self.wide.is_empty() {
                self.wide_grid.for_each_near(sender.pos, self.wide_reach, |i| cands.push(i));
            }
            // Grid order is cell order; the loss draws must follow receiver order.
            self.candidates.sort_unstable();
            self.candidates.dedup();
            let r2 = offer.range_m * offer.range_m;
            for &rx in &self.candidates {
                if rx == offer.from {
                    continue;
                }
                let node = nodes[rx as usize];
                let d2 = (node.pos - sender.pos).norm_squared();
                if d2 > r2 && d2 > node.rx_range_m * node.rx_range_m {
                    continue;
                }
                let p = node.pos;
                if self.config.occlusion && obstacles.iter().any(|o| o.blocks_segment(sender.pos, p)) {
                    self.counters.occluded += 1;
                    continue;
                }
                // A draw per reception in range and in sight, lossy or not (p = 0 never loses):
                // the draws follow receiver order.
                if self.rng.chance(self.config.loss_probability) {
                    self.counters.lost += 1;
                    continue;
                }
                self.counters.deliveries += 1;
                self.counters.bytes_delivered += offer.len as u64;
                deliver(k, rx);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn medium(occlusion: bool, loss: f64) -> Medium {
        let bounds = Rect { min: Vec2::zeros(), max: Vec2::new(3.0, 3.0) };
        Medium::new(
            MediumConfig { occlusion, loss_probability: loss, max_payload_bytes: 100 },
            bounds,
            0.5,
            Rng::stream(9, crate::rng::stream::RADIO, 0),
        )
    }

    fn node(x: f64, y: f64) -> Node {
        Node { pos: Vec2::new(x, y), alive: true, rx_range_m: 0.0 }
    }

    fn heard(m: &mut Medium, nodes: &[Node], offers: &[Offer], obstacles: &[Rect]) -> Vec<(usize, u32)> {
        let mut out = Vec::new();
        m.route(nodes, offers, obstacles, |k, rx| out.push((k, rx)));
        out
    }

    #[test]
    fn in_range_hears_out_of_range_does_not() {
        let mut m = medium(false, 0.0);
        let nodes = [node(1.0, 1.0), node(1.4, 1.0), node(1.6, 1.0), node(2.9, 2.9)];
        let got = heard(&mut m, &nodes, &[Offer { from: 0, range_m: 0.5, len: 10 }], &[]);
        assert_eq!(got, vec![(0, 1)]);
        assert_eq!(m.counters.deliveries, 1);
        assert_eq!(m.counters.broadcasts, 1);
    }

    #[test]
    fn bytes_are_counted_per_broadcast_and_per_delivery() {
        let mut m = medium(false, 0.0);
        // Node 0 is heard by 1 and 2; node 3 by nobody.
        let nodes = [node(1.0, 1.0), node(1.2, 1.0), node(1.0, 1.2), node(2.9, 2.9)];
        let offers = [Offer { from: 0, range_m: 0.5, len: 10 }, Offer { from: 3, range_m: 0.5, len: 7 }];
        assert_eq!(heard(&mut m, &nodes, &offers, &[]).len(), 2);
        assert_eq!((m.counters.bytes, m.counters.bytes_delivered), (17, 20));
        heard(&mut m, &nodes, &offers, &[]);
        assert_eq!((m.counters.bytes, m.counters.bytes_delivered), (34, 40), "counters add up over ticks");
    }

    #[test]
    fn the_range_is_inclusive_at_its_boundary() {
        // Exactly representable: 0.5 m apart, a range of 0.5 m.
        let mut m = medium(false, 0.0);
        let nodes = [node(1.0, 1.0), node(1.5, 1.0), node(1.0, 1.5 + 1e-9)];
        let got = heard(&mut m, &nodes, &[Offer { from: 0, range_m: 0.5, len: 10 }], &[]);
        assert_eq!(got, vec![(0, 1)], "at the range hears, a nanometre beyond does not");
    }

    #[test]
    fn k1_a_receive_range_hears_senders_whose_own_range_falls_short() {
        let mut m = medium(false, 0.0);
        let mut nodes = [node(0.25, 2.0), node(2.0, 2.0), node(2.1, 2.0), node(2.9, 2.9)];
        // Node 1 is a station with a sensitive receiver; node 3 one with a short one.
        nodes[1].rx_range_m = 2.6;
        nodes[3].rx_range_m = 0.3;
        let offers = [Offer { from: 0, range_m: 0.5, len: 10 }, Offer { from: 2, range_m: 0.5, len: 10 }];
        let got = heard(&mut m, &nodes, &offers, &[]);
        // Node 0 (1.75 m from node 1) reaches only node 1; node 2 reaches node 1 by its own range
        // (once, not twice) and node 3 by neither (1.1 m, beyond both ranges).
        assert_eq!(got, vec![(0, 1), (1, 1)]);
        // A dead station hears nothing; with the receive range at the boundary it hears.
        nodes[1].alive = false;
        assert_eq!(heard(&mut m, &nodes, &offers, &[]), vec![]);
        nodes[1].alive = true;
        nodes[1].rx_range_m = 1.75;
        assert_eq!(heard(&mut m, &nodes, &offers[..1], &[]), vec![(0, 1)]);
        // Walls occlude a receive range like any other link.
        let mut occluded = medium(true, 0.0);
        let wall = Rect::from_center(Vec2::new(1.0, 2.0), Vec2::new(0.2, 0.2));
        assert!(heard(&mut occluded, &nodes, &offers[..1], &[wall]).is_empty());
        assert_eq!(occluded.counters.occluded, 1);
    }

    /// Who hears whom, by comparing every pair: the reference the grids must equal.
    fn heard_by_every_pair(nodes: &[Node], offers: &[Offer], obstacles: &[Rect]) -> Vec<(usize, u32)> {
        let mut out = Vec::new();
        for (k, o) in offers.iter().enumerate() {
            let s = nodes[o.from as usize];
            for (rx, n) in nodes.iter().enumerate() {
                let d2 = (n.pos - s.pos).norm_squared();
                let in_range = d2 <= o.range_m * o.range_m || d2 <= n.rx_range_m * n.rx_range_m;
                let sight = !obstacles.iter().any(|ob| ob.blocks_segment(s.pos, n.pos));
                if s.alive && n.alive && rx != o.from as usize && in_range && sight {
                    out.push((k, rx as u32));
                }
            }
        }
        out
    }

    proptest::proptest! {
        /// Senders and receivers anywhere in (and a little beyond) a 10 m arena, some receivers
        /// with a receive range of their own from a few centimetres to the whole arena, some
        /// dead, behind walls or not: the medium delivers exactly what comparing every pair
        /// delivers, in the same order.
        #[test]
        fn deliveries_are_those_of_comparing_every_pair(
            nodes in proptest::collection::vec(
                (-0.5f64..10.5, -0.5f64..10.5, proptest::prop_oneof![
                    4 => proptest::strategy::Just(0.0),
                    2 => 0.01f64..3.0,
                    1 => proptest::strategy::Just(15.0),
                ], proptest::prelude::any::<u8>()),
                1..60,
            ),
            offers in proptest::collection::vec((0usize..60, 0.0f64..2.5), 0..30),
            occlusion in proptest::prelude::any::<bool>(),
        ) {
            let nodes: Vec<Node> = nodes
                .iter()
                .map(|&(x, y, rx, a)| Node { pos: Vec2::new(x, y), alive: a % 8 != 0, rx_range_m: rx })
                .collect();
            let mut offers: Vec<Offer> = offers
                .iter()
                .map(|&(from, range_m)| Offer { from: (from % nodes.len()) as u32, range_m, len: 10 })
                .collect();
            offers.sort_by_key(|o| o.from);
            let walls = if occlusion { vec![Rect::from_center(Vec2::new(5.0, 5.0), Vec2::new(0.2, 6.0))] } else { vec![] };
            let bounds = Rect { min: Vec2::zeros(), max: Vec2::new(10.0, 10.0) };
            let mut m = Medium::new(
                MediumConfig { occlusion, loss_probability: 0.0, max_payload_bytes: 100 },
                bounds,
                0.5,
                Rng::stream(9, crate::rng::stream::RADIO, 0),
            );
            // Twice: the grids are refilled every tick.
            for _ in 0..2 {
                proptest::prop_assert_eq!(heard(&mut m, &nodes, &offers, &walls), heard_by_every_pair(&nodes, &offers, &walls));
            }
        }
    }

    #[test]
    fn dead_nodes_neither_send_nor_hear() {
        let mut m = medium(false, 0.0);
        let mut nodes = [node(1.0, 1.0), node(1.2, 1.0), node(1.3, 1.0)];
        nodes[1].alive = false;
        let got = heard(
            &mut m,
            &nodes,
            &[Offer { from: 0, range_m: 0.5, len: 10 }, Offer { from: 1, range_m: 0.5, len: 10 }],
            &[],
        );
        assert_eq!(got, vec![(0, 2)]);
    }

    #[test]
    fn obstacle_occludes_when_enabled() {
        let wall = Rect::from_center(Vec2::new(1.2, 1.0), Vec2::new(0.05, 1.0));
        let nodes = [node(1.0, 1.0), node(1.4, 1.0)];
        let offers = [Offer { from: 0, range_m: 0.5, len: 10 }];
        let mut on = medium(true, 0.0);
        assert!(heard(&mut on, &nodes, &offers, &[wall]).is_empty());
        assert_eq!(on.counters.occluded, 1);
        let mut off = medium(false, 0.0);
        assert_eq!(heard(&mut off, &nodes, &offers, &[wall]).len(), 1);
    }

    #[test]
    fn dropped_is_the_sum_of_every_kind_of_drop() {
        let c = RadioCounters { lost: 2, occluded: 3, oversized: 5, dropped_invalid: 7, ..RadioCounters::default() };
        assert_eq!(c.dropped(), 17);
        assert_eq!(RadioCounters::default().dropped(), 0);
    }

    #[test]
    fn oversized_is_dropped_and_counted() {
        let mut m = medium(false, 0.0);
        let nodes = [node(1.0, 1.0), node(1.1, 1.0)];
        assert!(heard(&mut m, &nodes, &[Offer { from: 0, range_m: 0.5, len: 101 }], &[]).is_empty());
        assert_eq!(m.counters.oversized, 1);
        assert_eq!(m.counters.dropped(), 1);
        // Exactly the limit is not over it.
        assert_eq!(heard(&mut m, &nodes, &[Offer { from: 0, range_m: 0.5, len: 100 }], &[]), vec![(0, 1)]);
        assert_eq!(m.counters.oversized, 1);
    }

    #[test]
    fn loss_rate_matches_probability() {
        let p = 0.3;
        let mut m = medium(false, p);
        let nodes = [node(1.0, 1.0), node(1.1, 1.0)];
        let offers = [Offer { from: 0, range_m: 0.5, len: 1 }];
        let n = 20_000;
        let mut got = 0usize;
        for _ in 0..n {
            got += heard(&mut m, &nodes, &offers, &[]).len();
        }
        let rate = 1.0 - got as f64 / n as f64;
        // 4 standard deviations of a binomial proportion at n = 20000 is about 0.013.
        assert!((rate - p).abs() < 0.013, "loss rate {rate}");
        assert_eq!(m.counters.lost as usize, n - got);
    }

    #[test]
    fn deliveries_come_in_sender_then_receiver_order() {
        let mut m = medium(false, 0.0);
        let nodes: Vec<Node> = (0..6).map(|i| node(0.2 + 0.3 * i as f64, 1.0)).collect();
        let offers: Vec<Offer> = [1u32, 3, 4].iter().map(|&f| Offer { from: f, range_m: 1.0, len: 1 }).collect();
        let got = heard(&mut m, &nodes, &offers, &[]);
        let mut sorted = got.clone();
        sorted.sort();
        assert_eq!(got, sorted);
        assert!(got.contains(&(0, 0)) && got.contains(&(2, 5)));
    }
}
