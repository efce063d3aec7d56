//! The jet colour map of every picture of a field: the slices of `wavesph spectrum` and the
//! particles of `wavesph render`, so that one colour means one place in its range in both.

/// The jet colour map: blue at 0, cyan, green, yellow, red at 1 (sRGB bytes). `t` outside
/// [0, 1] takes the colour of the nearer end (values above `--range` stay red).
pub fn jet(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let band = |centre: f32| ((1.5 - (4.0 * t - centre).abs()).clamp(0.0, 1.0) * 255.0) as u8;
    [band(3.0), band(2.0), band(1.0)]
}

#[cfg(test)]
mod tests {
    use super::jet;

    #[test]
    fn ends_are_dark_blue_and_dark_red_and_the_middle_pale_green() {
        assert_eq!(jet(0.0), [0, 0, 127]);
        assert_eq!(jet(0.5), [127, 255, 127]);
        assert_eq!(jet(1.0), [127, 0, 0]);
        assert_eq!(jet(-1.0), jet(0.0));
        assert_eq!(jet(3.0), jet(1.0));
    }
}
