//! The free surface of a run as polylines in the x–y plane, and the air it traps.
//!
//! The fluid's colour function `c(x) = Σ_j V_j W(|x − x_j|, h_j)` (V = m/ρ, the
//! base smoothing length h0) is 1 inside a body of particles and falls to 1/2 at the
//! body's edge, half a spacing beyond the outermost particle centres, where the
//! kernel covers the particles and the empty half-space equally. The free surface is
//! the line `c = 1/2`, traced by marching squares on a node grid of spacing
//! [`GRID_PER_SPACING`] dx over the tank's inside. Fixed wall particles count towards
//! `c`, so the line does not follow the wetted walls; a moving gate does not, so the
//! lifted gate leaves no outline in the air. The grid keeps one spacing away from the
//! walls, where the walls' own colour stays below 1/2.
//!
//! The grid's air nodes (`c < 1/2`) are split into 4-connected regions. The region
//! that reaches the grid's top row is the open air above the water; every other
//! region is air trapped inside the fluid, a cavity. Each polyline borders one
//! region, so the surface seen from the open air (what a photograph through the
//! tank's side shows, overturning jets included) is told apart from cavity outlines.
//!
//! In 3-D the same is done in the plane through the middle of the tank's width.

use crate::kernel::{Kernel, KernelAt};
use serde::Serialize;
use std::collections::HashMap;

/// Grid spacing of the colour function, in particle spacings.
pub const GRID_PER_SPACING: f64 = 0.5;

/// Trapped air regions smaller than this many particle areas (dx²) are counted as
/// gaps in a disordered fluid, not as cavities.
pub const MIN_CAVITY_AREA_IN_DX2: f64 = 2.0;

/// One particle's share of the colour function.
#[derive(Clone, Copy, Debug)]
pub struct Source<const D: usize> {
    /// Position \[m\].
    pub x: [f64; D],
    /// Volume m/ρ \[m^D\].
    pub volume: f64,
    /// Smoothing length \[m\].
    pub h: f64,
}

/// Where and how finely the colour function is sampled.
#[derive(Clone, Copy, Debug)]
pub struct Region {
    /// Lower corner of the x–y rectangle \[m\].
    pub lo: [f64; 2],
    /// Upper corner \[m\].
    pub hi: [f64; 2],
    /// Node spacing \[m\].
    pub cell: f64,
    /// Coordinates of the plane along the axes after x and y (3-D: z) \[m\].
    pub plane: [f64; 1],
    /// Particle spacing dx \[m\], for the cavity threshold.
    pub spacing: f64,
}

/// What a polyline borders on its air side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Side {
    /// The open air above the water.
    OpenAir,
    /// The trapped air region with this index into [`Profile::cavities`], or a gap
    /// too small to count as a cavity (`None`).
    Trapped(Option<usize>),
}

/// A polyline of the free surface.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    /// Points along the line \[m\].
    pub points: Vec<[f64; 2]>,
    /// Whether the last point joins the first.
    pub closed: bool,
    /// What the air side is.
    pub side: Side,
}

/// A region of air enclosed by fluid.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Cavity {
    /// Area \[m²\] (its grid nodes times a cell's area).
    pub area: f64,
    /// Centroid \[m\].
    pub centroid: [f64; 2],
    /// Bounding box: lower corner \[m\].
    pub lo: [f64; 2],
    /// Bounding box: upper corner \[m\].
    pub hi: [f64; 2],
}

/// The free surface at one instant.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    /// Simulated time \[s\].
    pub time: f64,
    /// Polylines of `c = 1/2`.
    pub curves: Vec<Curve>,
    /// Trapped air regions of at least [`MIN_CAVITY_AREA_IN_DX2`] dx², largest first.
    pub cavities: Vec<Cavity>,
}

impl Profile {
    /// Traces the surface of `sources` in `region`, with kernel `K` in dimension `D`.
    pub fn extract<K: Kernel, const D: usize>(
        time: f64,
        sources: &[Source<D>],
        region: &Region,
    ) -> Self {
        let grid = ColourGrid::sample::<K, D>(sources, region);
        let labels = grid.air_regions();
        let cavities = labels.cavities(&grid, region);
        let curves = grid.trace(&labels, &cavities.1);
        Self {
            time,
            curves,
            cavities: cavities.0,
        }
    }

    /// The polylines that face the open air.
    pub fn open_air(&self) -> impl Iterator<Item = &Curve> {
        self.curves.iter().filter(|c| c.side == Side::OpenAir)
    }

    /// The outline of the main water body: the longest polyline facing the open
    /// air (droplets and jets that have come off are shorter).
    pub fn main_body(&self) -> Option<&Curve> {
        self.open_air().max_by_key(|c| c.points.len())
    }

    /// The front of the main body: the largest x of its outline higher than
    /// `above` \[m\]; `None` when none of it is.
    pub fn front(&self, above: f64) -> Option<f64> {
        self.main_body()?
            .points
            .iter()
            .filter(|p| p[1] > above)
            .map(|p| p[0])
            .reduce(f64::max)
    }

    /// Distance from `p` to the nearest segment of a polyline facing the open air
    /// \[m\]; infinite when there is none.
    pub fn distance_to_open_surface(&self, p: [f64; 2]) -> f64 {
        self.open_air()
            .flat_map(segments)
            .map(|(a, b)| point_segment_distance(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// The highest point of the open-air surface above `x` \[m\]: the top of the
    /// water column there; `None` where no line crosses `x`.
    pub fn top_at(&self, x: f64) -> Option<f64> {
        self.open_air()
            .flat_map(segments)
            .filter_map(|(a, b)| {
                let (lo, hi) = if a[0] <= b[0] { (a, b) } else { (b, a) };
                if x < lo[0] || x > hi[0] {
                    return None;
                }
                if hi[0] == lo[0] {
                    return Some(lo[1].max(hi[1]));
                }
                let s = (x - lo[0]) / (hi[0] - lo[0]);
                Some(lo[1] + s * (hi[1] - lo[1]))
            })
            .reduce(f64::max)
    }

    /// Writes the polylines as CSV: `curve,x_m,y_m,cavity`, one row per point, where
    /// `cavity` is 0 for a line facing the open air, `k ≥ 1` for the outline of
    /// cavity `k` (1 = the largest) and −1 for a gap too small to count. A closed
    /// line repeats its first point at the end. ParaView reads it with "Table To
    /// Points".
    ///
    /// The file's folder is created if missing.
    ///
    /// # Errors
    /// [`crate::output::OutputError`] when the folder or file cannot be written.
    pub fn write_csv(&self, path: &std::path::Path) -> crate::output::Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(crate::output::io_error(dir))?;
        }
        let mut csv = crate::output::CsvSeries::create(path, &["curve", "x_m", "y_m", "cavity"])?;
        for (k, curve) in self.curves.iter().enumerate() {
            let cavity = match curve.side {
                Side::OpenAir => 0.0,
                Side::Trapped(Some(c)) => (c + 1) as f64,
                Side::Trapped(None) => -1.0,
            };
            let first = curve.points.first().filter(|_| curve.closed);
            for p in curve.points.iter().chain(first) {
                csv.row(&[k as f64, p[0], p[1], cavity])?;
            }
        }
        Ok(())
    }
}

fn segments(c: &Curve) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    let closing = if c.closed && c.points.len() > 2 {
        Some((c.points[c.points.len() - 1], c.points[0]))
    } else {
        None
    };
    c.points.windows(2).map(|w| (w[0], w[1])).chain(closing)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let s = if len2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = [ap[0] - s * ab[0], ap[1] - s * ab[1]];
    d[0].hypot(d[1])
}

/// The colour function minus 1/2 at the grid's nodes, row by row (x fastest).
struct ColourGrid {
    nx: usize,
    ny: usize,
    lo: [f64; 2],
    cell: f64,
    f: Vec<f64>,
}

impl ColourGrid {
    fn sample<K: Kernel, const D: usize>(sources: &[Source<D>], region: &Region) -> Self {
        let cell = region.cell;
        let nx = ((region.hi[0] - region.lo[0]) / cell).floor() as usize + 1;
        let ny = ((region.hi[1] - region.lo[1]) / cell).floor() as usize + 1;
        let support = sources.iter().map(|s| s.h).fold(0.0, f64::max) * K::SUPPORT;
        // Sources near the plane, binned in x–y cells of the largest support.
        let in_plane = |s: &&Source<D>| {
            (2..D).all(|k| (s.x[k] - region.plane[k - 2]).abs() < K::SUPPORT * s.h)
        };
        // Bins at least one support wide (wider only where the grid is coarser than
        // that), so that a node's sources lie in its bin and the eight around it.
        let width = support.max(cell);
        let bin_of = |x: f64, y: f64| {
            (
                ((x - region.lo[0]) / width).floor() as i64,
                ((y - region.lo[1]) / width).floor() as i64,
            )
        };
        // Each source with its kernel, set up once rather than at every node. The
        // bins form a dense array over the nodes' bins `0..=last` and two more on
        // each side (a node's bin may round to `last + 1`), indexed from −2: a source
        // further out reaches no node. (A hash map keyed by bin spent two thirds of
        // the sampling in its lookups.)
        type Bin<'a, const D: usize, K> = Vec<(&'a Source<D>, KernelAt<f64, D, K>)>;
        const PAD: i64 = 2;
        let last = |k: usize| ((region.hi[k] - region.lo[k]) / width).floor() as i64;
        let (bins_x, bins_y) = if support > 0.0 {
            (last(0) + 1 + 2 * PAD, last(1) + 1 + 2 * PAD)
        } else {
            (0, 0)
        };
        let slot = |(bx, by): (i64, i64)| {
            let (bx, by) = (bx + PAD, by + PAD);
            ((0..bins_x).contains(&bx) && (0..bins_y).contains(&by))
                .then(|| (by * bins_x + bx) as usize)
        };
        let mut bins: Vec<Bin<'_, D, K>> = Vec::new();
        bins.resize_with((bins_x * bins_y) as usize, Vec::new);
        for s in sources.iter().filter(in_plane) {
            if s.x[0].is_finite() && s.x[1].is_finite() {
                if let Some(b) = slot(bin_of(s.x[0], s.x[1])) {
                    bins[b].push((s, KernelAt::new(s.h)));
                }
            }
        }
        let mut f = vec![-0.5; nx * ny];
        if support > 0.0 {
            for j in 0..ny {
                for i in 0..nx {
                    let mut node = [0.0; D];
                    node[0] = region.lo[0] + i as f64 * cell;
                    node[1] = region.lo[1] + j as f64 * cell;
                    node[2..D].copy_from_slice(&region.plane[..D - 2]);
                    let (bx, by) = bin_of(node[0], node[1]);
                    let mut c = 0.0;
                    for ox in -1..=1 {
                        for oy in -1..=1 {
                            let Some(b) = slot((bx + ox, by + oy)) else {
                                continue;
                            };
                            for (s, w) in &bins[b] {
                                let r = (0..D)
                                    .map(|k| (node[k] - s.x[k]).powi(2))
                                    .sum::<f64>()
                                    .sqrt();
                                if r < w.support() {
                                    c += s.volume * w.w(r);
                                }
                            }
                        }
                    }
                    f[j * nx + i] = c - 0.5;
                }
            }
        }
        Self {
            nx,
            ny,
            lo: region.lo,
            cell,
            f,
        }
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.f[j * self.nx + i]
    }

    fn is_fluid(&self, i: usize, j: usize) -> bool {
        self.at(i, j) >= 0.0
    }

    fn node(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.lo[0] + i as f64 * self.cell,
            self.lo[1] + j as f64 * self.cell,
        ]
    }

    /// Labels the air nodes by 4-connected region; region 0 is the one that
    /// reaches the top row (the open air), if any.
    fn air_regions(&self) -> AirLabels {
        const NONE: u32 = u32::MAX;
        let mut label = vec![NONE; self.nx * self.ny];
        let mut sizes = Vec::new();
        let mut next = 1u32;
        let mut stack = Vec::new();
        // The open air first, seeded from the whole top row.
        let flood = |seeds: &mut Vec<(usize, usize)>, id: u32, label: &mut Vec<u32>| {
            let mut count = 0usize;
            while let Some((i, j)) = seeds.pop() {
                let k = j * self.nx + i;
                if label[k] != NONE || self.is_fluid(i, j) {
                    continue;
                }
                label[k] = id;
                count += 1;
                if i > 0 {
                    seeds.push((i - 1, j));
                }
                if i + 1 < self.nx {
                    seeds.push((i + 1, j));
                }
                if j > 0 {
                    seeds.push((i, j - 1));
                }
                if j + 1 < self.ny {
                    seeds.push((i, j + 1));
                }
            }
            count
        };
        stack.extend((0..self.nx).map(|i| (i, self.ny - 1)));
        sizes.push(flood(&mut stack, 0, &mut label));
        for j in 0..self.ny {
            for i in 0..self.nx {
                if label[j * self.nx + i] == NONE && !self.is_fluid(i, j) {
                    stack.push((i, j));
                    sizes.push(flood(&mut stack, next, &mut label));
                    next += 1;
                }
            }
        }
        AirLabels { label, sizes }
    }

    /// Marching squares: the polylines of `f = 0`, each with the side it faces.
    fn trace(&self, labels: &AirLabels, cavity_of_region: &[Option<usize>]) -> Vec<Curve> {
        // An edge crossing is keyed by its lower-left node and direction
        // (0 = along x, 1 = along y); each segment joins two crossings.
        let key = |i: usize, j: usize, dir: usize| (j * self.nx + i) * 2 + dir;
        let mut segs: Vec<([usize; 2], u32)> = Vec::new();
        for j in 0..self.ny.saturating_sub(1) {
            for i in 0..self.nx.saturating_sub(1) {
                // Corners counter-clockwise from the lower left.
                let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let fluid = corners.map(|(a, b)| self.is_fluid(a, b));
                // Edges: bottom, right, top, left; edge e joins corners e and e + 1.
                let edges = [
                    key(i, j, 0),
                    key(i + 1, j, 1),
                    key(i, j + 1, 0),
                    key(i, j, 1),
                ];
                let cut: Vec<usize> = (0..4).filter(|&e| fluid[e] != fluid[(e + 1) % 4]).collect();
                let air_label = |c: usize| labels.label[corners[c].1 * self.nx + corners[c].0];
                match cut.len() {
                    2 => {
                        let air = (0..4).find(|&c| !fluid[c]).unwrap_or(0);
                        segs.push(([edges[cut[0]], edges[cut[1]]], air_label(air)));
                    }
                    4 => {
                        // A saddle: the centre's value decides which corners connect.
                        let centre = (0..4)
                            .map(|c| self.at(corners[c].0, corners[c].1))
                            .sum::<f64>()
                            / 4.0;
                        let centre_fluid = centre >= 0.0;
                        // Cut around each corner unlike the centre: corner c touches
                        // edges c - 1 and c.
                        for c in (0..4).filter(|&c| fluid[c] != centre_fluid) {
                            let air = if fluid[c] { (c + 1) % 4 } else { c };
                            segs.push(([edges[(c + 3) % 4], edges[c]], air_label(air)));
                        }
                    }
                    _ => {}
                }
            }
        }
        let point = |k: usize| {
            let dir = k % 2;
            let n = k / 2;
            let (i, j) = (n % self.nx, n / self.nx);
            let (i2, j2) = if dir == 0 { (i + 1, j) } else { (i, j + 1) };
            let (fa, fb) = (self.at(i, j), self.at(i2, j2));
            let s = if fa != fb { fa / (fa - fb) } else { 0.5 };
            let (a, b) = (self.node(i, j), self.node(i2, j2));
            [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
        };
        // Chain segments through shared crossings.
        let mut at_edge: HashMap<usize, Vec<usize>> = HashMap::new();
        for (s, (ends, _)) in segs.iter().enumerate() {
            for &e in ends {
                at_edge.entry(e).or_default().push(s);
            }
        }
        let mut used = vec![false; segs.len()];
        let mut curves = Vec::new();
        let other = |s: usize, e: usize| {
            let [a, b] = segs[s].0;
            if a == e {
                b
            } else {
                a
            }
        };
        let next_seg = |e: usize, used: &[bool]| {
            at_edge
                .get(&e)
                .and_then(|list| list.iter().copied().find(|&s| !used[s]))
        };
        for start in 0..segs.len() {
            if used[start] {
                continue;
            }
            used[start] = true;
            let mut votes: HashMap<u32, usize> = HashMap::new();
            *votes.entry(segs[start].1).or_default() += 1;
            // Walk forward from the segment's second end, then backward from its first.
            let [first, second] = segs[start].0;
            let mut forward = vec![first, second];
            let mut e = second;
            while let Some(s) = next_seg(e, &used) {
                used[s] = true;
                *votes.entry(segs[s].1).or_default() += 1;
                e = other(s, e);
                forward.push(e);
            }
            let closed = forward.len() > 2 && forward.last() == forward.first();
            if closed {
                forward.pop();
            } else {
                let mut e = first;
                let mut backward = Vec::new();
                while let Some(s) = next_seg(e, &used) {
                    used[s] = true;
                    *votes.entry(segs[s].1).or_default() += 1;
                    e = other(s, e);
                    backward.push(e);
                }
                backward.reverse();
                backward.extend(forward);
                forward = backward;
            }
            let region = votes
                .into_iter()
                .max_by_key(|&(label, n)| (n, std::cmp::Reverse(label)))
                .map_or(0, |(label, _)| label);
            let side = if region == 0 && labels.sizes[0] > 0 {
                Side::OpenAir
            } else {
                Side::Trapped(cavity_of_region.get(region as usize).copied().flatten())
            };
            curves.push(Curve {
                points: forward.into_iter().map(point).collect(),
                closed,
                side,
            });
        }
        curves
    }
}

struct AirLabels {
    /// Region of each node (`u32::MAX` for fluid).
    label: Vec<u32>,
    /// Nodes per region; region 0 is the open air (possibly empty).
    sizes: Vec<usize>,
}

impl AirLabels {
    /// The trapped regions large enough to be cavities, largest first, and for each
    /// region its index among them.
    fn cavities(&self, grid: &ColourGrid, region: &Region) -> (Vec<Cavity>, Vec<Option<usize>>) {
        let cell_area = grid.cell * grid.cell;
        let min_nodes = MIN_CAVITY_AREA_IN_DX2 * region.spacing * region.spacing / cell_area;
        /// Sum of node positions and bounding box of one region.
        struct Extent {
            sum: [f64; 2],
            lo: [f64; 2],
            hi: [f64; 2],
        }
        let mut sums: HashMap<u32, Extent> = HashMap::new();
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let l = self.label[j * grid.nx + i];
                if l == 0 || l == u32::MAX || (self.sizes[l as usize] as f64) < min_nodes {
                    continue;
                }
                let p = grid.node(i, j);
                let e = sums.entry(l).or_insert(Extent {
                    sum: [0.0; 2],
                    lo: p,
                    hi: p,
                });
                for (k, &pk) in p.iter().enumerate() {
                    e.sum[k] += pk;
                    e.lo[k] = e.lo[k].min(pk);
                    e.hi[k] = e.hi[k].max(pk);
                }
            }
        }
        let mut found: Vec<(u32, Cavity)> = sums
            .into_iter()
            .map(|(l, Extent { sum, lo, hi })| {
                let n = self.sizes[l as usize] as f64;
                (
                    l,
                    Cavity {
                        area: n * cell_area,
                        centroid: [sum[0] / n, sum[1] / n],
                        lo,
                        hi,
                    },
                )
            })
            .collect();
        found.sort_by(|a, b| b.1.area.total_cmp(&a.1.area).then(a.0.cmp(&b.0)));
        let mut index = vec![None; self.sizes.len()];
        for (k, (l, _)) in found.iter().enumerate() {
            index[*l as usize] = Some(k);
        }
        (found.into_iter().map(|(_, c)| c).collect(), index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    /// A block of particles on a lattice of spacing `dx`, cells `[x0, x1) × [y0, y1)`,
    /// minus the cells for which `hole` is true.
    fn block(dx: f64, x: [f64; 2], y: [f64; 2], hole: impl Fn(f64, f64) -> bool) -> Vec<Source<2>> {
        let mut out = Vec::new();
        let (nx, ny) = (
            ((x[1] - x[0]) / dx).round() as usize,
            ((y[1] - y[0]) / dx).round() as usize,
        );
        for j in 0..ny {
            for i in 0..nx {
                let p = [x[0] + (i as f64 + 0.5) * dx, y[0] + (j as f64 + 0.5) * dx];
                if !hole(p[0], p[1]) {
                    out.push(Source {
                        x: p,
                        volume: dx * dx,
                        h: 1.3 * dx,
                    });
                }
            }
        }
        out
    }

    fn region(dx: f64, hi: [f64; 2]) -> Region {
        Region {
            lo: [0.0, 0.0],
            hi,
            cell: GRID_PER_SPACING * dx,
            plane: [0.0],
            spacing: dx,
        }
    }

    #[test]
    fn a_flat_layer_has_its_surface_half_a_spacing_above_the_top_row() {
        // Particles fill y in [-0.1, 0.05): the top row's centres are at 0.045 and
        // the body's edge at 0.05. The floor sits below the grid.
        let dx = 0.01;
        let sources = block(dx, [-0.1, 1.1], [-0.1, 0.05], |_, _| false);
        let p = Profile::extract::<CubicSpline, 2>(0.0, &sources, &region(dx, [1.0, 0.2]));
        assert!(p.cavities.is_empty());
        let open: Vec<_> = p.open_air().collect();
        assert_eq!(open.len(), 1, "{:?}", p.curves.len());
        for x in [0.1, 0.37, 0.5, 0.9] {
            let top = p.top_at(x).expect("the line crosses every x");
            assert!((top - 0.05).abs() < 0.05 * dx, "top at {x}: {top}");
            assert!((p.distance_to_open_surface([x, 0.08]) - 0.03).abs() < 0.05 * dx);
        }
    }

    #[test]
    fn air_enclosed_by_fluid_is_a_cavity_and_its_outline_is_not_open_air() {
        let dx = 0.01;
        let (cx, cy, r) = (0.5, 0.1, 0.04);
        let sources = block(dx, [-0.1, 1.1], [-0.1, 0.2], |x, y| {
            (x - cx).hypot(y - cy) < r
        });
        let p = Profile::extract::<CubicSpline, 2>(0.0, &sources, &region(dx, [1.0, 0.3]));
        assert_eq!(p.cavities.len(), 1, "{:?}", p.cavities);
        let c = p.cavities[0];
        let exact = std::f64::consts::PI * r * r;
        // The outline sits half a spacing inside the empty disc's edge.
        let expected = std::f64::consts::PI * (r - 0.5 * dx).powi(2);
        assert!(
            (c.area - expected).abs() < 0.25 * exact,
            "area {} vs {expected}",
            c.area
        );
        assert!((c.centroid[0] - cx).abs() < 0.2 * dx && (c.centroid[1] - cy).abs() < 0.2 * dx);
        let outline: Vec<_> = p
            .curves
            .iter()
            .filter(|k| k.side == Side::Trapped(Some(0)))
            .collect();
        assert_eq!(outline.len(), 1);
        assert!(outline[0].closed);
        // The open surface is the top at y = 0.2, not the cavity.
        assert!((p.distance_to_open_surface([cx, cy]) - 0.1).abs() < 0.1 * dx);
    }

    #[test]
    fn an_overturning_tongue_is_seen_from_the_open_air_on_both_faces() {
        // A layer with a tongue sticking out sideways above an open gap: the tongue's
        // underside faces the open air through the gap's open end.
        let dx = 0.01;
        let mut sources = block(dx, [-0.1, 1.1], [-0.1, 0.03], |_, _| false);
        sources.extend(block(dx, [0.2, 0.3], [0.03, 0.2], |_, _| false));
        sources.extend(block(dx, [0.3, 0.6], [0.12, 0.2], |_, _| false));
        let p = Profile::extract::<CubicSpline, 2>(0.0, &sources, &region(dx, [1.0, 0.4]));
        assert!(p.cavities.is_empty());
        // A point just below the tongue is one gap-half from its underside.
        let d = p.distance_to_open_surface([0.45, 0.1]);
        assert!((d - 0.02).abs() < 0.1 * dx, "distance {d}");
        // Closing the gap's end traps it.
        sources.extend(block(dx, [0.6, 0.7], [0.03, 0.2], |_, _| false));
        let p = Profile::extract::<CubicSpline, 2>(0.0, &sources, &region(dx, [1.0, 0.4]));
        assert_eq!(p.cavities.len(), 1);
        let expected = (0.3 - dx) * (0.09 - dx);
        assert!((p.cavities[0].area - expected).abs() < 0.2 * expected);
    }

    #[test]
    fn segment_distance() {
        assert_eq!(
            point_segment_distance([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]),
            1.0
        );
        assert_eq!(
            point_segment_distance([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]),
            5.0
        );
        assert_eq!(
            point_segment_distance([2.0, 1.0], [-1.0, 0.0], [1.0, 0.0]),
            2f64.sqrt()
        );
    }
}
