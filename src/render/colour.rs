//! The jet colour map of every picture of a field: the slices of `wavesph spectrum` and the
//! particles of `wavesph render`, so that one colour means one place in its range in both.

/// The jet colour map: blue at 0, cyan, green, yellow, red at 1 (sRGB bytes). `t` outside
/// [0, 1] takes the colour of the nearer end (values above `--range` stay red).
pub fn jet(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let band = |centre: f32| ((1.5 - (4.0 * t - centre).abs()).clamp(0.0, 1.0) * 255.0) as u8;
    [band(3.0), band(2.0), band(1.0)]
}

/// The entries of [`jet_table`]: enough that neighbours differ by at most one level in a
/// channel, as the map's channels change by 4 x 255 levels over its length.
pub const JET_TABLE: usize = 1024;

/// The jet colour map at [`JET_TABLE`] evenly spaced positions from 0 to 1, each packed as
/// RGBA8 (red in the low byte, an opaque alpha): the table that a shader colouring
/// particles on the device looks their colour up in (render.wgsl's `ramp`).
pub fn jet_table() -> Vec<u32> {
    (0..JET_TABLE)
        .map(|k| {
            let [r, g, b] = jet(k as f32 / (JET_TABLE - 1) as f32);
            u32::from_le_bytes([r, g, b, 255])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_dark_blue_and_dark_red_and_the_middle_pale_green() {
        assert_eq!(jet(0.0), [0, 0, 127]);
        assert_eq!(jet(0.5), [127, 255, 127]);
        assert_eq!(jet(1.0), [127, 0, 0]);
        assert_eq!(jet(-1.0), jet(0.0));
        assert_eq!(jet(3.0), jet(1.0));
    }

    #[test]
    fn the_table_is_the_map_from_end_to_end_a_level_a_step_at_most() {
        let table = jet_table();
        let rgb = |c: u32| {
            let [r, g, b, a] = c.to_le_bytes();
            assert_eq!(a, 255);
            [r, g, b]
        };
        assert_eq!(rgb(table[0]), jet(0.0));
        assert_eq!(rgb(table[JET_TABLE - 1]), jet(1.0));
        assert_eq!(rgb(table[JET_TABLE / 2]), jet(512.0 / 1023.0));
        for pair in table.windows(2) {
            let [a, b] = [pair[0], pair[1]].map(rgb);
            assert!(
                a.iter().zip(b).all(|(x, y)| x.abs_diff(y) <= 1),
                "{a:?} {b:?}"
            );
        }
    }
}
