//! What the particles of a picture are coloured by: a per-particle quantity of the frame and
//! the range of it that the colour map spans, linearly or on a log scale.

/// A per-particle quantity of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Field {
    /// |u|, from the `vx vy vz` columns.
    Speed,
    /// The wavelet turbulence energy e of Eq. 4, the `energy` column.
    Energy,
    /// The energy of the vortex sub-particles, sum_L E_L (Eq. 10-11), the `sub_energy` column.
    SubEnergy,
    /// The SPH density, the `density` column.
    Density,
    /// The pressure of the equation of state, the `pressure` column.
    Pressure,
}

impl Field {
    /// Every field, in the order of the command line.
    pub const ALL: [Field; 5] = [
        Field::Speed,
        Field::Energy,
        Field::SubEnergy,
        Field::Density,
        Field::Pressure,
    ];

    /// The name on the command line (and the column of a frame, but for speed).
    pub fn name(self) -> &'static str {
        match self {
            Field::Speed => "speed",
            Field::Energy => "energy",
            Field::SubEnergy => "sub_energy",
            Field::Density => "density",
            Field::Pressure => "pressure",
        }
    }

    /// The field in words, for the colour bar.
    pub fn title(self) -> &'static str {
        match self {
            Field::Speed => "speed |u|",
            Field::Energy => "wavelet energy e",
            Field::SubEnergy => "sub-particle energy",
            Field::Density => "density",
            Field::Pressure => "pressure",
        }
    }

    /// The SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Field::Speed => "m/s",
            Field::Energy | Field::SubEnergy => "m²/s²",
            Field::Density => "kg/m³",
            Field::Pressure => "Pa",
        }
    }
}

/// Where the values of a field fall on the colour map: `lo` at its blue end, `hi` at its red
/// end, values beyond them at the nearer end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    pub lo: f32,
    pub hi: f32,
    /// Positions go with log(value): equal ratios, equal steps of colour.
    pub log: bool,
}

/// The share of the values below the automatic range and the share above it: the colour map
/// spans the 1st to the 99th percentile, so that a few extreme particles do not press all
/// the others into one end.
const TAIL: f64 = 0.01;

/// The lowest automatic `lo` of a log scale, as a share of `hi`: six decades.
const LOG_DECADES: f32 = 1e-6;

impl Scale {
    /// The scale of `values`: `range` where given, else the 1st to the 99th percentile of
    /// the values (of the positive ones on a log scale, `lo` at most six decades below `hi`).
    /// A range of one value is widened so that it has a width.
    pub fn of(values: &[f32], range: Option<[f32; 2]>, log: bool) -> Scale {
        let [lo, hi] = range.unwrap_or_else(|| {
            let mut v: Vec<f32> = values
                .iter()
                .copied()
                .filter(|x| x.is_finite() && (!log || *x > 0.0))
                .collect();
            if v.is_empty() {
                return if log { [1e-6, 1.0] } else { [0.0, 1.0] };
            }
            v.sort_unstable_by(f32::total_cmp);
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
            let (lo, hi) = (at(TAIL), at(1.0 - TAIL));
            if log {
                [lo.max(hi * LOG_DECADES), hi]
            } else {
                [lo, hi]
            }
        });
        let (lo, hi) = match (lo < hi, log) {
            (true, _) => (lo, hi),
            (false, true) => (lo / 2.0, lo * 2.0),
            (false, false) => (lo - lo.abs().max(1e-6), lo + lo.abs().max(1e-6)),
        };
        Scale { lo, hi, log }
    }

    /// Where `value` falls on the colour map, 0 at `lo` to 1 at `hi` (outside for values
    /// beyond them; a value not above 0 on a log scale is at 0).
    pub fn position(&self, value: f32) -> f32 {
        if self.log {
            if value <= 0.0 {
                return 0.0;
            }
            (value / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (value - self.lo) / (self.hi - self.lo)
        }
    }

    /// The value at position `t` of the colour map, the inverse of [`Scale::position`].
    pub fn value(&self, t: f32) -> f32 {
        if self.log {
            self.lo * (self.hi / self.lo).powf(t)
        } else {
            self.lo + t * (self.hi - self.lo)
        }
    }
}

/// A number as a label shows it: three significant figures, in scientific notation outside
/// 0.01 to 10,000.
pub fn label(x: f32) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".into()
    } else if !(0.01..10_000.0).contains(&a) {
        format!("{x:.2e}")
    } else {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_automatic_range_leaves_out_the_extreme_percent_at_each_end() {
        let mut v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        v[100] = 1e9;
        let s = Scale::of(&v, None, false);
        assert_eq!((s.lo, s.hi), (1.0, 99.0));
        assert_eq!(s.position(50.0), 0.5);
        assert_eq!(Scale::of(&v, Some([0.0, 10.0]), false).position(5.0), 0.5);
    }

    #[test]
    fn a_log_scale_spans_the_positive_values_in_equal_ratios() {
        let v = [0.0, 1e-3, 1e-2, 1e-1, 1.0];
        let s = Scale::of(&v, Some([1e-3, 1.0]), true);
        assert!((s.position(1e-2) - 1.0 / 3.0).abs() < 1e-6);
        assert!((s.value(2.0 / 3.0) - 1e-1).abs() < 1e-6);
        assert_eq!(s.position(0.0), 0.0, "no energy is at the blue end");
        let auto = Scale::of(&[0.0, 1e-12, 1.0, 1.0], None, true);
        assert_eq!((auto.lo, auto.hi), (1e-6, 1.0), "six decades at most");
    }

    #[test]
    fn a_range_of_one_value_is_widened() {
        let s = Scale::of(&[0.0; 10], None, false);
        assert!(s.lo < 0.0 && s.hi > 0.0);
        let s = Scale::of(&[1000.0; 10], None, false);
        assert!(s.lo < 1000.0 && s.hi > 1000.0);
        let s = Scale::of(&[], None, true);
        assert!(s.lo > 0.0 && s.lo < s.hi);
    }

    #[test]
    fn labels_keep_three_figures() {
        assert_eq!(label(0.0), "0");
        assert_eq!(label(1234.6), "1235");
        assert_eq!(label(0.5), "0.500");
        assert_eq!(label(12.345), "12.3");
        assert_eq!(label(1.5e-4), "1.50e-4");
        assert_eq!(label(-2.0e5), "-2.00e5");
    }
}
