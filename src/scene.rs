//! Initial particle layouts: the wet-bed dam break, the hydrostatic tank, and the
//! periodic shear flows (film down an inclined plane, Poiseuille, Couette).
//!
//! Everything sits on one lattice of spacing `dx` with sites at `(i + 1/2) dx`, so
//! fluid, walls and gate line up. Axis 1 (y) is vertical in 2-D and 3-D; in 3-D the
//! tank spans `[0, width]` along z. Tank length and width are rounded to whole
//! multiples of `dx`, and the gate to the nearest lattice column, so that every
//! fluid particle starts `dx` from its neighbours and `dx/2` from a wall plane.

use crate::boundary::{BoundaryModel, Motion, Wall};
use crate::eos::Tait;
use crate::kernel::Kernel;
use crate::neighbours::Periodicity;
use crate::particles::{Particles, Seed};
use crate::primitives::Primitives;
use crate::{Real, Vector};

pub use crate::primitives::FAR;

/// The particles, walls and the facts about them that a run reports.
pub struct Scene<T: Real, const D: usize> {
    /// Particle store (fluid first).
    pub particles: Particles<T, D>,
    /// Wall boxes: the tank's (floor, side walls, lid), then the solid boxes.
    pub walls: Vec<Wall<T, D>>,
    /// How each wall moves, one per wall.
    pub motions: Vec<Motion>,
    /// Each wall's name (`floor`, `wall_x0`, … for the tank's; the box's own).
    pub wall_names: Vec<String>,
    /// Fluid particles outside this box have leaked.
    pub container: (Vector<T, D>, Vector<T, D>),
    /// The tank length actually used (a multiple of `dx`).
    pub length: f64,
    /// The gate position actually used (the x of the wall box named `gate`).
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

/// The site of lattice index `idx` in f64, z = 0 in 2-D.
fn site_of<const D: usize>(idx: &[i64; D], dx: f64) -> [f64; 3] {
    std::array::from_fn(|k| if k < D { site(idx[k], dx) } else { 0.0 })
}

impl Primitives {
    /// Lays the particles and walls for boundary model `B` and kernel `K`, with
    /// hydrostatic initial densities under `eos` and gravity `g`:
    /// - fluid on every lattice site inside a block, at the density of the
    ///   hydrostatic pressure below that block's top;
    /// - the tank's walls as boxes unbounded outwards (floor, the ends along x, in
    ///   3-D the sides along z, the lid of a closed tank), and each solid box;
    /// - for a model with boundary particles, its layers: every lattice site within
    ///   the layers' thickness of the tank's inside, or of a solid box's faces,
    ///   that lies inside a wall box belongs to the first such box (so corners and
    ///   boxes that meet get each site once); a plate gets one layer of particles on
    ///   its plane, over the tank's inside. A wall particle starts at the hydrostatic
    ///   density of the nearest block ([`Primitives::surface_near`]), ρ0 beyond them.
    ///   For a model without particles, a plate is given a thickness of `dx`, so that
    ///   a particle cannot step across it unseen.
    pub fn build<T: Real, const D: usize, K: Kernel, B: BoundaryModel>(
        &self,
        smoothing_ratio: f64,
        eos: &Tait<T>,
        g: f64,
    ) -> Scene<T, D> {
        sphlab_dimensions::assert_supported::<D>();
        let dx = self.dx;
        let tank = &self.tank;
        let columns = |a: f64| (a / dx).round().max(1.0) as i64;
        let (nx, nz) = (columns(tank.length), columns(tank.width));
        let h = T::lit(smoothing_ratio * dx);
        let volume = sphlab_dimensions::volume_of_spacing::<D>(dx);
        let rho0 = eos.rho0.to_f64();
        let hydrostatic = |y: f64, surface: f64| -> T {
            let b = eos.stiffness_at(T::lit(y));
            let p = rho0 * g * (surface - y).max(0.0);
            eos.density_for_pressure(T::lit(p), b)
        };
        let point =
            |idx: &[i64; D]| -> Vector<T, D> { Vector::from_fn(|k, _| T::lit(site(idx[k], dx))) };
        let seed = |x: Vector<T, D>, rho: T| Seed {
            x,
            v: Vector::zeros(),
            rho,
            m: rho * T::lit(volume),
            h,
        };
        let interior = |k: usize| if k == 0 { nx } else { nz };

        let top = self.blocks.iter().map(|b| b.hi[1]).fold(0.0, f64::max);
        let mut lo = [0i64; D];
        let mut hi = [0i64; D];
        hi[0] = nx;
        hi[1] = (top / dx).ceil() as i64 + 1;
        if D == 3 {
            hi[2] = nz;
        }
        let fluid: Vec<Seed<T, D>> = lattice::<D>(lo, hi)
            .into_iter()
            .filter_map(|idx| {
                let x = point(&idx);
                let block = self.block_at(&site_of(&idx, dx))?;
                Some(seed(x, hydrostatic(x[1].to_f64(), block.hi[1])))
            })
            .collect();

        // The tank's walls, then the solid boxes.
        let far = T::lit(FAR);
        let zero = T::zero();
        let wall_rows = (tank.height / dx).round() as i64;
        let still = Vector::<T, D>::zeros();
        let mut walls = Vec::new();
        // In the order of `Primitives::wall_names`.
        let mut boxed = |set: &dyn Fn(&mut Vector<T, D>, &mut Vector<T, D>)| {
            let mut lo = Vector::from_element(-far);
            let mut hi = Vector::from_element(far);
            set(&mut lo, &mut hi);
            walls.push(Wall {
                lo,
                hi,
                velocity: still,
            });
        };
        boxed(&|_, hi| hi[1] = zero);
        boxed(&|_, hi| hi[0] = zero);
        boxed(&|lo, _| lo[0] = T::lit(tank.length));
        if D == 3 {
            boxed(&|_, hi| hi[2] = zero);
            boxed(&|lo, _| lo[2] = T::lit(tank.width));
        }
        if tank.closed {
            boxed(&|lo, _| lo[1] = T::lit(wall_rows as f64 * dx));
        }
        let mut motions: Vec<Motion> = walls.iter().map(|_| Motion::constant([0.0; 3])).collect();
        let tank_walls = walls.len();
        let half_plate = if B::HAS_PARTICLES { 0.0 } else { 0.5 * dx };
        for s in &self.solids {
            let plate = s.plate_axis(D);
            let velocity = s.motion.velocity(0.0);
            walls.push(Wall {
                lo: Vector::from_fn(|k, _| {
                    T::lit(if plate == Some(k) {
                        s.lo[k] - half_plate
                    } else {
                        s.lo[k]
                    })
                }),
                hi: Vector::from_fn(|k, _| {
                    T::lit(if plate == Some(k) {
                        s.hi[k] + half_plate
                    } else {
                        s.hi[k]
                    })
                }),
                velocity: Vector::from_fn(|k, _| T::lit(velocity[k])),
            });
            motions.push(s.motion.clone());
        }

        let support_layers = (K::SUPPORT * smoothing_ratio).ceil() as i64;
        let layers = B::layers(support_layers as usize) as i64;
        let thickness = layers as f64 * dx;
        let mut boundary = Vec::new();
        if B::HAS_PARTICLES && layers > 0 {
            for k in 0..D {
                lo[k] = -layers;
                hi[k] = interior(k) + layers;
            }
            lo[1] = -layers;
            hi[1] = wall_rows + if tank.closed { layers } else { 0 };
            for idx in lattice::<D>(lo, hi) {
                let x = point(&idx);
                let Some(w) = walls.iter().position(|w| w.contains(&x)) else {
                    continue;
                };
                let depth = walls[w].depth(&x);
                if depth.to_f64() >= thickness {
                    continue;
                }
                let at = site_of(&idx, dx);
                let surface = self
                    .surface_near(&at, thickness)
                    .unwrap_or(f64::NEG_INFINITY);
                let mut s = seed(x, hydrostatic(x[1].to_f64(), surface));
                s.v = walls[w].velocity;
                boundary.push((s, w as u16, depth));
            }
            // Plates: one layer on the plane, over the tank's inside.
            for (j, s) in self.solids.iter().enumerate() {
                let Some(a) = s.plate_axis(D) else { continue };
                let w = tank_walls + j;
                for k in 0..D {
                    lo[k] = 0;
                    hi[k] = if k == 1 { wall_rows } else { interior(k) };
                }
                lo[a] = 0;
                hi[a] = 1;
                for idx in lattice::<D>(lo, hi) {
                    let mut x = point(&idx);
                    x[a] = T::lit(s.lo[a]);
                    let mut at = site_of(&idx, dx);
                    at[a] = s.lo[a];
                    let inside = (0..D).all(|k| k == a || (s.lo[k] <= at[k] && at[k] < s.hi[k]));
                    if !inside {
                        continue;
                    }
                    let surface = self
                        .surface_near(&at, thickness)
                        .unwrap_or(f64::NEG_INFINITY);
                    let mut seeded = seed(x, hydrostatic(x[1].to_f64(), surface));
                    seeded.v = walls[w].velocity;
                    boundary.push((seeded, w as u16, zero));
                }
            }
        }

        let gate_wall = self
            .solids
            .iter()
            .position(|s| s.name == "gate")
            .map(|j| tank_walls + j);
        let gate_x = gate_wall.map(|w| {
            let s = &self.solids[w - tank_walls];
            0.5 * (s.lo[0] + s.hi[0])
        });
        let mut c_lo = Vector::zeros();
        let mut c_hi = Vector::from_element(far);
        c_hi[0] = T::lit(tank.length);
        if D == 3 {
            c_hi[2] = T::lit(tank.width);
        }
        if tank.closed {
            c_hi[1] = T::lit(wall_rows as f64 * dx);
        }
        c_lo[1] = zero;
        Scene {
            particles: Particles::new(&fluid, &boundary),
            walls,
            motions,
            wall_names: self.wall_names(),
            container: (c_lo, c_hi),
            length: tank.length,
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
        let motions = walls
            .iter()
            .map(|w| Motion::constant_of(&w.velocity))
            .collect();
        let wall_names = ["floor", "lid"][..walls.len()]
            .iter()
            .map(|n| n.to_string())
            .collect();
        Scene {
            particles: Particles::new(&fluid, &boundary),
            walls,
            motions,
            wall_names,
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
