//! A tank's geometry as primitives: the tank itself, boxes of water
//! (`[[fluid_block]]`) and solid boxes (`[[wall_box]]`: obstacles, gates), in f64 and
//! in the case's units, before any particle is laid.
//!
//! Every tank geometry is expressed this way: `kind = "tank"` names its primitives
//! directly, and the presets expand into them ([`Primitives::of`]): `dam_break` is
//! the tank, the reservoir and the downstream layer as two blocks, and the gate as a
//! plate moving up; `hydrostatic` is the tank and one block. A case may add blocks
//! and boxes to a preset's. [`Primitives::build`] lays the particles
//! ([`crate::scene`]); [`Primitives::check`] refuses what cannot be laid.
//!
//! The lattice has spacing `dx` and sites at `(i + 1/2) dx` from the tank's corner
//! at the origin; the tank's length and width are rounded to whole multiples of
//! `dx`, so that its walls lie on lattice lines. A block holds the sites inside
//! `[lo, hi)`; a solid box is best given with faces on lattice lines too (elsewhere
//! its first layer of particles lies up to `dx` inside the face).

use crate::boundary::Motion;
use crate::case::{Case, CaseError, Geometry};

/// A value large enough to stand for an unbounded side of a box \[m\].
pub const FAR: f64 = 1.0e6;

/// The tank: walls below `y = 0`, before `x = 0` and past `x = length` (and, in 3-D,
/// before `z = 0` and past `z = width`), up to `height`; a lid above it when closed.
#[derive(Clone, Debug, PartialEq)]
pub struct TankShape {
    /// Inner length along x, a multiple of `dx` \[m\].
    pub length: f64,
    /// Wall height \[m\].
    pub height: f64,
    /// Inner width along z, a multiple of `dx` (3-D only) \[m\].
    pub width: f64,
    /// A lid at the top.
    pub closed: bool,
    /// The length, height and width the case gave, before rounding \[m\].
    pub given: [f64; 3],
}

/// A box of water at rest.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Its name, for messages.
    pub name: String,
    /// The case key that gave it (`fluid_block[2]`, or `geometry` for a preset's).
    pub key: String,
    /// Lower corner \[m\] (z is 0 in 2-D).
    pub lo: [f64; 3],
    /// Upper corner \[m\].
    pub hi: [f64; 3],
}

/// A solid box, possibly of zero thickness along one axis (a plate).
#[derive(Clone, Debug, PartialEq)]
pub struct Solid {
    /// Its name, for messages and probes.
    pub name: String,
    /// The case key that gave it (`wall_box[0]`, or `geometry` for a preset's).
    pub key: String,
    /// Lower corner \[m\].
    pub lo: [f64; 3],
    /// Upper corner \[m\].
    pub hi: [f64; 3],
    /// How it moves.
    pub motion: Motion,
}

/// The names of the walls of a case, in the order the scene lays them: a tank's own
/// (`floor`, `wall_x0`, `wall_x1`, in 3-D `wall_z0`, `wall_z1`, then `lid` when
/// closed) and its solid boxes'; a film's `floor`; a channel's `floor` and `lid`.
pub fn wall_names(case: &Case) -> Vec<String> {
    match (&case.geometry, Primitives::of(case)) {
        (_, Some(p)) => p.wall_names(),
        (Geometry::Channel(_), None) => vec!["floor".into(), "lid".into()],
        _ => vec!["floor".into()],
    }
}

/// How a dam break's gate moves: `gate_motion`'s table, else up at `gate_speed`;
/// removed at `gate_remove_at`.
pub fn gate_motion(d: &crate::case::DamBreak) -> Motion {
    Motion {
        remove_at: d.gate_remove_at,
        ..match &d.gate_motion {
            Some(rows) => Motion::table_of(rows),
            None => Motion::constant([0.0, d.gate_speed, 0.0]),
        }
    }
}

impl Solid {
    /// The axis along which the box has zero thickness, if it is a plate.
    pub fn plate_axis(&self, dimension: usize) -> Option<usize> {
        (0..dimension).find(|&k| self.hi[k] <= self.lo[k])
    }
}

/// A tank geometry's primitives at a resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Primitives {
    /// Lattice spacing \[m\].
    pub dx: f64,
    /// Spatial dimension.
    pub dimension: usize,
    /// The tank.
    pub tank: TankShape,
    /// Water, in order (a site in two blocks belongs to the first).
    pub blocks: Vec<Block>,
    /// Solid boxes, in order.
    pub solids: Vec<Solid>,
}

/// The first three entries of `values`, 0 past its end.
fn corner(values: &[f64]) -> [f64; 3] {
    std::array::from_fn(|k| values.get(k).copied().unwrap_or(0.0))
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl Primitives {
    /// The names of its walls, in the order [`Primitives::build`] lays them: the
    /// tank's, then the solid boxes' (see [`wall_names`]).
    pub fn wall_names(&self) -> Vec<String> {
        let mut names = vec!["floor", "wall_x0", "wall_x1"];
        if self.dimension == 3 {
            names.extend(["wall_z0", "wall_z1"]);
        }
        if self.tank.closed {
            names.push("lid");
        }
        names
            .into_iter()
            .map(String::from)
            .chain(self.solids.iter().map(|s| s.name.clone()))
            .collect()
    }
    /// The primitives of a tank case (its preset's, then its own blocks and boxes);
    /// `None` for the periodic cells (film, channel), which are no tanks. Expects
    /// a case whose fields [`Case::validate`] has checked one by one.
    pub fn of(case: &Case) -> Option<Self> {
        let dx = case.spacing();
        let g = &case.geometry;
        let snap = |a: f64| (a / dx).round().max(1.0) * dx;
        let tank = TankShape {
            length: snap(g.tank_length()),
            height: g.tank_height(),
            width: snap(g.tank_width()),
            closed: matches!(g, Geometry::Tank(t) if t.closed),
            given: [g.tank_length(), g.tank_height(), g.tank_width()],
        };
        let preset = |name: &str, lo: [f64; 3], hi: [f64; 3]| Block {
            name: name.to_owned(),
            key: "geometry".to_owned(),
            lo,
            hi,
        };
        let (mut blocks, mut solids) = (Vec::new(), Vec::new());
        match g {
            Geometry::Film(_) | Geometry::Channel(_) => return None,
            Geometry::DamBreak(d) => {
                // The gate on the lattice column nearest its requested place; the
                // reservoir fills the columns before it, the layer those after it.
                let col = (d.reservoir_length / dx - 0.5).round().max(1.0);
                let xg = (col + 0.5) * dx;
                blocks.push(preset(
                    "reservoir",
                    [0.0; 3],
                    [col * dx, d.reservoir_depth, tank.width],
                ));
                if d.layer_depth > 0.0 {
                    blocks.push(preset(
                        "layer",
                        [(col + 1.0) * dx, 0.0, 0.0],
                        [tank.length, d.layer_depth, tank.width],
                    ));
                }
                solids.push(Solid {
                    name: "gate".to_owned(),
                    key: "geometry".to_owned(),
                    lo: [xg, 0.0, -FAR],
                    hi: [xg, tank.height, FAR],
                    motion: gate_motion(d),
                });
            }
            Geometry::Hydrostatic(h) => {
                blocks.push(preset(
                    "water",
                    [0.0; 3],
                    [tank.length, h.depth, tank.width],
                ));
            }
            Geometry::Tank(_) => {}
        }
        for (i, b) in case.fluid_blocks.iter().enumerate() {
            blocks.push(Block {
                name: b.name.clone(),
                key: format!("fluid_block[{i}]"),
                lo: corner(&b.lo),
                hi: corner(&b.hi),
            });
        }
        for (i, w) in case.wall_boxes.iter().enumerate() {
            let mut motion = match (&w.motion, &w.velocity) {
                (Some(rows), _) => Motion::table_of(rows),
                (None, Some(v)) => Motion::constant(corner(v)),
                (None, None) => Motion::constant([0.0; 3]),
            };
            motion.remove_at = w.remove_at;
            solids.push(Solid {
                name: w.name.clone(),
                key: format!("wall_box[{i}]"),
                lo: corner(&w.lo),
                hi: corner(&w.hi),
                motion,
            });
        }
        Some(Self {
            dx,
            dimension: case.dimension,
            tank,
            blocks,
            solids,
        })
    }

    /// The inside of the tank along axis `k` \[m\] (up to the wall height along y): the
    /// larger of the given and the rounded extent, so that a block may reach the
    /// walls the case wrote (it is filled within the rounded tank).
    fn inside(&self, k: usize) -> f64 {
        let rounded = [self.tank.length, self.tank.height, self.tank.width][k];
        rounded.max(self.tank.given[k])
    }

    /// Refuses what cannot be laid: a block of zero size, one that holds no lattice
    /// site, one that reaches outside the tank, one that overlaps a solid box, and a
    /// box of zero size along more than one axis.
    ///
    /// # Errors
    /// [`CaseError::Invalid`] naming the block's or box's key and name.
    pub fn check(&self) -> Result<(), CaseError> {
        let d = self.dimension;
        let named = |key: &str, name: &str| {
            if key == "geometry" {
                format!("the geometry's {name}")
            } else {
                format!("`{name}`")
            }
        };
        for s in &self.solids {
            let flat: Vec<&str> = (0..d)
                .filter(|&k| s.hi[k] <= s.lo[k])
                .map(|k| AXES[k])
                .collect();
            if flat.len() > 1 || (0..d).any(|k| s.hi[k] < s.lo[k]) {
                return Err(CaseError::invalid(
                    &s.key,
                    format!(
                        "{} has hi below or equal to lo along {}: a box needs hi > lo on \
                         every axis, or hi = lo along one axis for a plate (a gate)",
                        named(&s.key, &s.name),
                        flat.join(" and ")
                    ),
                ));
            }
        }
        let tolerance = 1e-9 * self.dx;
        for b in &self.blocks {
            let it = named(&b.key, &b.name);
            if let Some(k) = (0..d).find(|&k| b.hi[k] <= b.lo[k]) {
                return Err(CaseError::invalid(
                    &b.key,
                    format!(
                        "{it} has zero size along {} (lo = {}, hi = {}): hi must exceed lo \
                         on every axis",
                        AXES[k], b.lo[k], b.hi[k]
                    ),
                ));
            }
            for (k, axis) in AXES.iter().enumerate().take(d) {
                let top = self.inside(k);
                if b.lo[k] < -tolerance || b.hi[k] > top + tolerance {
                    return Err(CaseError::invalid(
                        &b.key,
                        format!(
                            "{it} reaches outside the tank: along {} it spans [{}, {}] m, \
                             the tank's inside [0, {top}] m",
                            axis, b.lo[k], b.hi[k]
                        ),
                    ));
                }
            }
            if let Some(k) = (0..d).find(|&k| self.sites(b.lo[k], b.hi[k]).is_empty()) {
                return Err(CaseError::invalid(
                    &b.key,
                    format!(
                        "{it} holds no particle: along {} it spans [{}, {}] m, which holds \
                         no lattice site (i + 1/2) dx, dx = {}; make it at least dx thick",
                        AXES[k], b.lo[k], b.hi[k], self.dx
                    ),
                ));
            }
            for s in &self.solids {
                let overlaps = (0..d).all(|k| {
                    if s.hi[k] <= s.lo[k] {
                        b.lo[k] < s.lo[k] && s.lo[k] < b.hi[k]
                    } else {
                        b.hi[k].min(s.hi[k]) - b.lo[k].max(s.lo[k]) > tolerance
                    }
                });
                if overlaps {
                    // Name what the case wrote: a preset's block cannot be moved.
                    let key = if b.key == "geometry" { &s.key } else { &b.key };
                    return Err(CaseError::invalid(
                        key,
                        format!(
                            "{it} overlaps {} ({}): water cannot start inside a wall; \
                             move or shrink one of them",
                            named(&s.key, &s.name),
                            s.key
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Lattice indices `i` with the site `(i + 1/2) dx` in `[lo, hi)`.
    fn sites(&self, lo: f64, hi: f64) -> std::ops::Range<i64> {
        let first = (lo / self.dx - 0.5).ceil() as i64;
        let mut last = (hi / self.dx - 0.5).ceil() as i64;
        while last > first && ((last - 1) as f64 + 0.5) * self.dx >= hi {
            last -= 1;
        }
        first..last.max(first)
    }

    /// The block holding the point `x` (its first `dimension` coordinates), if any.
    pub fn block_at(&self, x: &[f64; 3]) -> Option<&Block> {
        let d = self.dimension;
        self.blocks
            .iter()
            .find(|b| (0..d).all(|k| b.lo[k] <= x[k] && x[k] < b.hi[k]))
    }

    /// The top of the water a wall particle at `x` starts below: that of the block
    /// nearest along x, then along z, among those whose footprint (x, and z in 3-D),
    /// grown by `reach`, holds `x`; the first such block on a tie; `None` beyond
    /// every footprint.
    pub fn surface_near(&self, x: &[f64; 3], reach: f64) -> Option<f64> {
        let out = |b: &Block, k: usize| (b.lo[k] - x[k]).max(x[k] - b.hi[k]).max(0.0);
        let tie = 1e-9 * self.dx;
        let mut best: Option<(f64, f64, f64)> = None;
        for b in &self.blocks {
            let (ox, oz) = (out(b, 0), if self.dimension == 3 { out(b, 2) } else { 0.0 });
            if ox.max(oz) > reach {
                continue;
            }
            let nearer = match best {
                None => true,
                Some((bx, bz, _)) => ox < bx - tie || (ox <= bx + tie && oz < bz - tie),
            };
            if nearer {
                best = Some((ox, oz, b.hi[1]));
            }
        }
        best.map(|(_, _, top)| top)
    }
}
