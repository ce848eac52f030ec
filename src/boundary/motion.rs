//! How a wall box moves: a velocity that is constant or piecewise linear in time,
//! and an optional time at which the box and its particles leave the run.
//!
//! The velocity at time `t` interpolates linearly between the rows of the table
//! `[t_k, v_k]` and holds the first row's before it and the last row's after it; a
//! table of one row is a constant velocity. The solver reads it at the start of each
//! step and moves the box (and its particles) by that velocity over the step, so a
//! table is followed to first order in the step. Removal takes effect at the start of
//! the first step that begins at or after `remove_at`: the box stops acting (it
//! contains nothing and is infinitely far from every point) and its boundary
//! particles are taken out of the store. Removal does no work on the fluid, so the
//! energy budget books nothing at that instant; the work the wall did while it moved
//! stays in `moving_wall_work`.

/// One wall's motion law, with velocities in f64 whatever the solver's precision
/// (the solver converts at each change).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Motion {
    /// `(t, velocity)` rows, times strictly increasing \[s, m/s\]; velocity
    /// components past the dimension are 0.
    pub table: Vec<(f64, [f64; 3])>,
    /// When the wall leaves the run \[s\]; `None`: never.
    pub remove_at: Option<f64>,
    /// Whether the removal has happened.
    pub removed: bool,
}

impl Motion {
    /// A constant velocity.
    pub fn constant(velocity: [f64; 3]) -> Self {
        Self {
            table: vec![(0.0, velocity)],
            remove_at: None,
            removed: false,
        }
    }

    /// A constant velocity given in the solver's precision (components past `D` are
    /// 0).
    pub fn constant_of<T: crate::Real, const D: usize>(velocity: &crate::Vector<T, D>) -> Self {
        Self::constant(std::array::from_fn(|k| {
            if k < D {
                velocity[k].to_f64()
            } else {
                0.0
            }
        }))
    }

    /// The law of a case's table `[[t, vx, vy(, vz)], …]` (rows validated: sorted
    /// by t, one velocity component per axis), missing components 0.
    pub fn table_of(rows: &[Vec<f64>]) -> Self {
        Self {
            table: rows
                .iter()
                .map(|r| {
                    let v = std::array::from_fn(|k| r.get(k + 1).copied().unwrap_or(0.0));
                    (r.first().copied().unwrap_or(0.0), v)
                })
                .collect(),
            ..Self::default()
        }
    }

    /// Whether the velocity can change in time (a table of more than one row).
    pub fn varies(&self) -> bool {
        self.table.len() > 1
    }

    /// The velocity at time `t` \[m/s\].
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let table = &self.table;
        match table.iter().position(|&(tk, _)| tk > t) {
            None => table.last().map_or([0.0; 3], |r| r.1),
            Some(0) => table[0].1,
            Some(k) => {
                let ((t0, v0), (t1, v1)) = (table[k - 1], table[k]);
                let s = (t - t0) / (t1 - t0);
                std::array::from_fn(|a| v0[a] + s * (v1[a] - v0[a]))
            }
        }
    }

    /// The acceleration at time `t` \[m/s²\]: the slope of the table's segment that
    /// holds `t` (0 before the first row, after the last and for a constant
    /// velocity). At a breakpoint it is the slope of the segment that starts there.
    pub fn acceleration(&self, t: f64) -> [f64; 3] {
        let table = &self.table;
        match table.iter().position(|&(tk, _)| tk > t) {
            None | Some(0) => [0.0; 3],
            Some(k) => {
                let ((t0, v0), (t1, v1)) = (table[k - 1], table[k]);
                std::array::from_fn(|a| (v1[a] - v0[a]) / (t1 - t0))
            }
        }
    }

    /// How far the law has moved the wall by time `t` from `t = 0` \[m\]: the
    /// integral of [`Motion::velocity`], exact for the piecewise-linear table.
    pub fn displacement(&self, t: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        let mut add = |from: f64, to: f64| {
            if to > from {
                let (a, b) = (self.velocity(from), self.velocity(to));
                for k in 0..3 {
                    out[k] += 0.5 * (a[k] + b[k]) * (to - from);
                }
            }
        };
        // Between breakpoints the velocity is linear, so the trapezoid is exact.
        let mut from = 0.0;
        for &(tk, _) in &self.table {
            if tk >= t {
                break;
            }
            add(from, tk);
            from = from.max(tk);
        }
        add(from, t);
        out
    }

    /// Whether the wall is due to leave the run at time `t` and has not yet.
    pub fn due_for_removal(&self, t: f64) -> bool {
        !self.removed && self.remove_at.is_some_and(|r| t >= r)
    }
}

#[cfg(test)]
mod tests {
    use super::Motion;

    #[test]
    fn a_table_interpolates_and_holds_its_ends() {
        let m = Motion {
            table: vec![(0.1, [0.0, 1.0, 0.0]), (0.3, [2.0, 3.0, 0.0])],
            remove_at: None,
            removed: false,
        };
        assert_eq!(m.velocity(0.0), [0.0, 1.0, 0.0]);
        let mid = m.velocity(0.2);
        assert!(
            (mid[0] - 1.0).abs() < 1e-12 && (mid[1] - 2.0).abs() < 1e-12,
            "{mid:?}"
        );
        assert_eq!(m.velocity(0.3), [2.0, 3.0, 0.0]);
        assert_eq!(m.velocity(9.0), [2.0, 3.0, 0.0]);
        assert_eq!(m.acceleration(0.05), [0.0; 3]);
        for t in [0.1, 0.2] {
            let a = m.acceleration(t);
            assert!(
                (a[0] - 10.0).abs() < 1e-9 && (a[1] - 10.0).abs() < 1e-9 && a[2] == 0.0,
                "{a:?} at {t}"
            );
        }
        assert_eq!(m.acceleration(0.3), [0.0; 3]);
        assert!(m.varies());
        assert!(!Motion::constant([1.0, 0.0, 0.0]).varies());
        // Held at 1 to 0.1 s, then up to 3 at 0.3 s (a mean of 2), then held.
        let y = m.displacement(0.5)[1];
        assert!((y - (0.1 + 0.4 + 0.6)).abs() < 1e-12, "{y}");
        let y = m.displacement(0.2)[1];
        assert!((y - (0.1 + 0.15)).abs() < 1e-12, "{y}");
        assert_eq!(
            Motion::constant([0.0, 1.5, 0.0]).displacement(0.2)[1],
            1.5 * 0.2
        );
    }

    #[test]
    fn removal_is_due_once_its_time_has_come() {
        let mut m = Motion::constant([0.0; 3]);
        assert!(!m.due_for_removal(1.0));
        m.remove_at = Some(0.5);
        assert!(!m.due_for_removal(0.4));
        assert!(m.due_for_removal(0.5));
        m.removed = true;
        assert!(!m.due_for_removal(0.6));
    }
}
