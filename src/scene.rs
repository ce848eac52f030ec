//! Initial particle layouts: the wet-bed dam break, the hydrostatic tank, and the
//! periodic shear flows (film down an inclined plane, Poiseuille, Couette).
//!
//! Everything sits on one lattice of spacing `dx` with sites at `(i + 1/2) dx`, so
//! fluid, walls and gate line up. Axis 1 (y) is vertical in 2-D and 3-D; in 3-D the
//! tank spans `[0, width]` along z. Tank length and width are rounded to whole
//! multiples of `dx`, and the gate to the nearest lattice column, so that every
//! fluid particle starts `dx` from its neighbours and `dx/2` from a wall plane.

use crate::boundary::{BoundaryModel, Wall};
use crate::eos::Tait;
use crate::kernel::Kernel;
use crate::neighbours::Periodicity;
use crate::particles::{Particles, Seed};
use crate::{Real, Vector};

/// A value large enough to stand for an unbounded side of a wall box or of the
/// container (a side at `±FAR` is open).
pub const FAR: f64 = 1.0e6;

/// A tank of water, possibly with a gate: the dimensions of the layout \[m\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TankLayout {
    /// Lattice spacing `dx`.
    pub dx: f64,
    /// `h = smoothing_ratio · dx`.
    pub smoothing_ratio: f64,
    /// Tank length along x (rounded to a multiple of `dx`).
    pub length: f64,
    /// Wall height.
    pub height: f64,
    /// Tank width along z (3-D only; rounded to a multiple of `dx`).
    pub width: f64,
    /// Water depth behind the gate (or everywhere without one).
    pub depth: f64,
    /// A gate at this x with this depth downstream of it, lifted at `gate_speed`.
    pub gate: Option<Gate>,
}

/// The dam-break gate and the water layer downstream of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    /// Requested gate position along x \[m\] (snapped to a lattice column).
    pub x: f64,
    /// Depth of the downstream layer \[m\].
    pub layer_depth: f64,
    /// Upward speed \[m/s\].
    pub speed: f64,
}

/// The particles, walls and the facts about them that a run reports.
pub struct Scene<T: Real, const D: usize> {
    /// Particle store (fluid first).
    pub particles: Particles<T, D>,
    /// Wall boxes: floor, side walls, and the gate last (if any).
    pub walls: Vec<Wall<T, D>>,
    /// Fluid particles outside this box have leaked.
    pub container: (Vector<T, D>, Vector<T, D>),
    /// The tank length actually used (a multiple of `dx`).
    pub length: f64,
    /// The gate position actually used.
    pub gate_x: Option<f64>,
    /// Index of the gate in `walls`.
    pub gate_wall: Option<usize>,
    /// Periodic axes of the layout (none for a tank).
    pub periodic: Periodicity<T, D>,
}

/// Sites `(i + 1/2) dx` for `i` in `range`.
fn site(i: i64, dx: f64) -> f64 {
    (i as f64 + 0.5) * dx
}

/// All integer lattice indices of a box `lo..hi` (per axis), in lexicographic order.
fn lattice<const D: usize>(lo: [i64; D], hi: [i64; D]) -> Vec<[i64; D]> {
    let mut out = Vec::new();
    if (0..D).any(|k| hi[k] <= lo[k]) {
        return out;
    }
    let mut idx = lo;
    loop {
        out.push(idx);
        let mut k = 0;
        loop {
            idx[k] += 1;
            if idx[k] < hi[k] {
                break;
            }
            idx[k] = lo[k];
            k += 1;
            if k == D {
                return out;
            }
        }
    }
}

impl TankLayout {
    /// Number of lattice columns along x, and along z in 3-D.
    fn columns(&self) -> (i64, i64) {
        (
            (self.length / self.dx).round().max(1.0) as i64,
            (self.width / self.dx).round().max(1.0) as i64,
        )
    }

    /// The gate's lattice column (the reservoir occupies the columns before it).
    fn gate_column(&self) -> Option<i64> {
        self.gate
            .map(|g| (g.x / self.dx - 0.5).round().max(1.0) as i64)
    }

    /// Height of the still water surface above column `i`.
    fn surface(&self, i: i64) -> f64 {
        match (self.gate, self.gate_column()) {
            (Some(g), Some(col)) if i > col => g.layer_depth,
            _ => self.depth,
        }
    }

    /// Builds the particles and walls for boundary model `B` and kernel `K`, with
    /// hydrostatic initial densities under `eos` and gravity `g`.
    pub fn build<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
        &self,
        eos: &Tait<T>,
        g: f64,
    ) -> Scene<T, D> {
        sphlab_dimensions::assert_supported::<D>();
        let dx = self.dx;
        let (nx, nz) = self.columns();
        let length = nx as f64 * dx;
        let width = nz as f64 * dx;
        let gate_col = self.gate_column();
        let h = T::lit(self.smoothing_ratio * dx);
        let volume = sphlab_dimensions::volume_of_spacing::<D>(dx);
        let rho0 = eos.rho0.to_f64();
        let hydrostatic = |y: f64, surface: f64| -> T {
            let b = eos.stiffness_at(T::lit(y));
            let p = rho0 * g * (surface - y).max(0.0);
            eos.density_for_pressure(T::lit(p), b)
        };
        let point = |idx: &[i64; D], x_shift: Option<f64>| -> Vector<T, D> {
            Vector::from_fn(|k, _| {
                let x = match (k, x_shift) {
                    (0, Some(x)) => x,
                    _ => site(idx[k], dx),
                };
                T::lit(x)
            })
        };
        let seed = |x: Vector<T, D>, rho: T| Seed {
            x,
            v: Vector::zeros(),
            rho,
            m: rho * T::lit(volume),
            h,
        };

        let rows = |depth: f64| (depth / dx).round() as i64;
        let mut lo = [0i64; D];
        let mut hi = [0i64; D];
        hi[0] = nx;
        hi[1] = rows(self.depth);
        if D == 3 {
            hi[2] = nz;
        }
        let fluid: Vec<Seed<T, D>> = lattice::<D>(lo, hi)
            .into_iter()
            .filter(|idx| {
                let col = idx[0];
                match gate_col {
                    Some(gc) if col == gc => false,
                    Some(gc) if col > gc => idx[1] < rows(self.surface(col)),
                    _ => true,
                }
            })
            .map(|idx| {
                let x = point(&idx, None);
                let rho = hydrostatic(x[1].to_f64(), self.surface(idx[0]));
                seed(x, rho)
            })
            .collect();

        // Wall boxes: the floor, the end walls along x and, in 3-D, along z.
        let far = T::lit(FAR);
        let zero = T::zero();
        let still = Vector::<T, D>::zeros();
        let mut walls = Vec::new();
        let boxed = |set: &dyn Fn(&mut Vector<T, D>, &mut Vector<T, D>)| {
            let mut lo = Vector::from_element(-far);
            let mut hi = Vector::from_element(far);
            set(&mut lo, &mut hi);
            Wall {
                lo,
                hi,
                velocity: still,
            }
        };
        walls.push(boxed(&|_, hi| hi[1] = zero));
        walls.push(boxed(&|_, hi| hi[0] = zero));
        walls.push(boxed(&|lo, _| lo[0] = T::lit(length)));
        if D == 3 {
            walls.push(boxed(&|_, hi| hi[2] = zero));
            walls.push(boxed(&|lo, _| lo[2] = T::lit(width)));
        }

        let support_layers = (K::SUPPORT * self.smoothing_ratio).ceil() as i64;
        let layers = B::layers(support_layers as usize) as i64;
        let wall_rows = (self.height / dx).round() as i64;
        let mut boundary = Vec::new();
        if B::HAS_PARTICLES && layers > 0 {
            lo[0] = -layers;
            hi[0] = nx + layers;
            lo[1] = -layers;
            hi[1] = wall_rows;
            if D == 3 {
                lo[2] = -layers;
                hi[2] = nz + layers;
            }
            for idx in lattice::<D>(lo, hi) {
                let x = point(&idx, None);
                if let Some(w) = walls.iter().position(|w| w.contains(&x)) {
                    boundary.push((
                        seed(x, hydrostatic(x[1].to_f64(), self.surface(idx[0]))),
                        w as u16,
                        walls[w].depth(&x),
                    ));
                }
            }
        }

        let mut gate_x = None;
        let mut gate_wall = None;
        if let (Some(gate), Some(col)) = (self.gate, gate_col) {
            let xg = site(col, dx);
            gate_x = Some(xg);
            // One layer on the gate plane; the reflective model gives the gate a
            // thickness of dx so that a particle cannot step across it unseen.
            let half_thickness = if B::HAS_PARTICLES { 0.0 } else { 0.5 * dx };
            let mut lo_g = Vector::from_element(-far);
            let mut hi_g = Vector::from_element(far);
            lo_g[0] = T::lit(xg - half_thickness);
            hi_g[0] = T::lit(xg + half_thickness);
            lo_g[1] = zero;
            hi_g[1] = T::lit(self.height);
            let mut velocity = Vector::zeros();
            velocity[1] = T::lit(gate.speed);
            let w = walls.len();
            walls.push(Wall {
                lo: lo_g,
                hi: hi_g,
                velocity,
            });
            gate_wall = Some(w);
            if B::HAS_PARTICLES {
                lo[0] = col;
                hi[0] = col + 1;
                lo[1] = 0;
                hi[1] = wall_rows;
                if D == 3 {
                    lo[2] = 0;
                    hi[2] = nz;
                }
                for idx in lattice::<D>(lo, hi) {
                    let x = point(&idx, Some(xg));
                    let mut s = seed(x, hydrostatic(x[1].to_f64(), self.depth));
                    s.v = velocity;
                    boundary.push((s, w as u16, zero));
                }
            }
        }

        let mut c_lo = Vector::zeros();
        let mut c_hi = Vector::from_element(far);
        c_hi[0] = T::lit(length);
        if D == 3 {
            c_hi[2] = T::lit(width);
        }
        c_lo[1] = zero;
        Scene {
            particles: Particles::new(&fluid, &boundary),
            walls,
            container: (c_lo, c_hi),
            length,
            gate_x,
            gate_wall,
            periodic: Periodicity::default(),
        }
    }
}

/// What bounds a [`ChannelLayout`] at `y = width`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ChannelTop {
    /// A free surface: the film down an inclined plane (SPEC §7).
    FreeSurface,
    /// A no-slip wall sliding along x at this speed \[m/s\] (0: plane Poiseuille
    /// flow; > 0 with no body force: Couette flow).
    Wall {
        /// Wall speed along +x \[m/s\].
        speed: f64,
    },
}

/// A periodic shear-flow cell: `sites` columns by `sites` rows of fluid (times
/// `sites` along z in 3-D) filling `[0, width]²`, on the lattice `(i + 1/2) dx` with
/// `dx = width / sites`; a no-slip wall at `y = 0`, [`ChannelTop`] at `y = width`;
/// periodic along x (and z) with period `repeats · width`. The fluid starts at rest with
/// density ρ0: there is no gravity across the layer, only the driving body force
/// along x, so the pressure is uniform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelLayout {
    /// Fluid particles across the layer (and along each periodic axis).
    pub sites: usize,
    /// Layer thickness `L` \[m\].
    pub width: f64,
    /// Copies of the `L × L` square along each periodic axis. The flow does not
    /// depend on x, so copies change nothing but let the period exceed three
    /// kernel supports, which the cell grid needs for exact minimum images (see
    /// [`ChannelLayout::repeats_for`]).
    pub repeats: usize,
    /// `h = smoothing_ratio · dx`.
    pub smoothing_ratio: f64,
    /// What bounds the layer at `y = width`.
    pub top: ChannelTop,
}

impl ChannelLayout {
    /// Lattice spacing `width / sites` \[m\].
    pub fn spacing(&self) -> f64 {
        self.width / self.sites as f64
    }

    /// The fewest copies of the square along a periodic axis that make the period
    /// at least three times the largest kernel support, `support · h_max`, for
    /// `sites` particles across.
    pub fn repeats_for(sites: usize, largest_support_in_dx: f64) -> usize {
        ((3.0 * largest_support_in_dx) / sites as f64)
            .ceil()
            .max(1.0) as usize
    }

    /// The period along x (and z) \[m\].
    pub fn period(&self) -> f64 {
        self.width * self.repeats.max(1) as f64
    }

    /// Builds the particles and walls for boundary model `B` and kernel `K`.
    pub fn build<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
        &self,
        eos: &Tait<T>,
    ) -> Scene<T, D> {
        sphlab_dimensions::assert_supported::<D>();
        let dx = self.spacing();
        let n = self.sites as i64;
        let columns = n * self.repeats.max(1) as i64;
        let mut extent = [columns; D];
        extent[1] = n;
        let h = T::lit(self.smoothing_ratio * dx);
        let rho0 = eos.rho0;
        let m = rho0 * T::lit(sphlab_dimensions::volume_of_spacing::<D>(dx));
        let seed = |idx: &[i64; D], v: Vector<T, D>| Seed {
            x: Vector::from_fn(|k, _| T::lit(site(idx[k], dx))),
            v,
            rho: rho0,
            m,
            h,
        };
        let fluid: Vec<Seed<T, D>> = lattice::<D>([0; D], extent)
            .iter()
            .map(|idx| seed(idx, Vector::zeros()))
            .collect();

        let far = T::lit(FAR);
        let mut floor = Wall {
            lo: Vector::from_element(-far),
            hi: Vector::from_element(far),
            velocity: Vector::zeros(),
        };
        floor.hi[1] = T::zero();
        let mut walls = vec![floor];
        if let ChannelTop::Wall { speed } = self.top {
            let mut lid = floor;
            lid.lo[1] = T::lit(self.width);
            lid.hi[1] = far;
            lid.velocity[0] = T::lit(speed);
            walls.push(lid);
        }

        let support_layers = (K::SUPPORT * self.smoothing_ratio).ceil() as usize;
        let layers = B::layers(support_layers) as i64;
        let mut boundary = Vec::new();
        if B::HAS_PARTICLES && layers > 0 {
            for (w, wall) in walls.iter().enumerate() {
                let (lo_row, hi_row) = if w == 0 {
                    (-layers, 0)
                } else {
                    (n, n + layers)
                };
                let mut lo = [0i64; D];
                let mut hi = extent;
                lo[1] = lo_row;
                hi[1] = hi_row;
                for idx in lattice::<D>(lo, hi) {
                    let s = seed(&idx, wall.velocity);
                    let depth = wall.depth(&s.x);
                    boundary.push((s, w as u16, depth));
                }
            }
        }

        let period = Some((T::zero(), T::lit(self.period())));
        let mut periodic = Periodicity::default();
        periodic.axes[0] = period;
        if D == 3 {
            periodic.axes[2] = period;
        }
        // Fluid that crosses the floor (or the lid) has leaked; the free surface
        // may rise a little, so the box stops two widths above it.
        let mut c_lo = Vector::from_element(-far);
        let mut c_hi = Vector::from_element(far);
        c_lo[1] = T::zero();
        c_hi[1] = T::lit(match self.top {
            ChannelTop::FreeSurface => 2.0 * self.width,
            ChannelTop::Wall { .. } => self.width,
        });
        Scene {
            particles: Particles::new(&fluid, &boundary),
            walls,
            container: (c_lo, c_hi),
            length: self.period(),
            gate_x: None,
            gate_wall: None,
            periodic,
        }
    }
}

/// A fully periodic box of fluid: `sites^D` particles on the lattice `(i + 1/2) dx`,
/// period `sites · dx` on every axis, no walls. Used by the momentum tests and the
/// benchmarks, where a bulk without boundaries is what is measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicBox {
    /// Lattice sites per axis.
    pub sites: usize,
    /// Lattice spacing \[m\].
    pub dx: f64,
    /// `h = smoothing_ratio · dx`.
    pub smoothing_ratio: f64,
    /// Initial density, also used for the mass `ρ dx^D` \[kg/m³\].
    pub density: f64,
    /// Each site is displaced by up to `± jitter · dx / 2` per axis, by a hash of
    /// its index (deterministic, no random-number state).
    pub jitter: f64,
}

impl PeriodicBox {
    /// The period `sites · dx` \[m\].
    pub fn period(&self) -> f64 {
        self.sites as f64 * self.dx
    }

    /// The particles, with velocity `velocity(x)` at each (jittered) position.
    pub fn particles<T: Real, const D: usize>(
        &self,
        velocity: impl Fn(&[f64; D]) -> [f64; D],
    ) -> Particles<T, D> {
        sphlab_dimensions::assert_supported::<D>();
        let n = self.sites as i64;
        let h = T::lit(self.smoothing_ratio * self.dx);
        let m = T::lit(self.density * sphlab_dimensions::volume_of_spacing::<D>(self.dx));
        let seeds: Vec<Seed<T, D>> = lattice::<D>([0; D], [n; D])
            .into_iter()
            .enumerate()
            .map(|(i, idx)| {
                let x: [f64; D] = std::array::from_fn(|k| {
                    site(idx[k], self.dx) + self.jitter * self.dx * hash_unit(i, k)
                });
                let v = velocity(&x);
                Seed {
                    x: Vector::from_fn(|k, _| T::lit(x[k])),
                    v: Vector::from_fn(|k, _| T::lit(v[k])),
                    rho: T::lit(self.density),
                    m,
                    h,
                }
            })
            .collect();
        Particles::new(&seeds, &[])
    }

    /// Every axis periodic on `[0, period)`.
    pub fn periodicity<T: Real, const D: usize>(&self) -> Periodicity<T, D> {
        Periodicity {
            axes: [Some((T::zero(), T::lit(self.period()))); D],
        }
    }
}

/// A value in `[-1/2, 1/2)` from a hash (SplitMix64) of `(i, axis)`.
pub fn hash_unit(i: usize, axis: usize) -> f64 {
    let mut z = (i as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((axis as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}
