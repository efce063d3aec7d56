//! Terrain height fields y = f(x, z) of `[[boundary]] type = "terrain"`: an expression in x and
//! z, or a greyscale image. The scene's validation builds them to check them; the setup samples
//! them into boundary particles.

use std::path::Path;

/// A terrain height field y = f(x, z).
pub enum HeightField {
    /// An evalexpr expression in x and z.
    Expression(evalexpr::Node),
    /// A greyscale image mapped onto `[min, max]`, bilinearly interpolated.
    Image {
        /// Heights, row-major, rows along z.
        heights: Vec<f32>,
        /// Image width and height in pixels.
        size: [usize; 2],
        /// Lower (x, z) corner.
        min: [f32; 2],
        /// Upper (x, z) corner.
        max: [f32; 2],
    },
}

impl HeightField {
    /// The height field of a terrain boundary: its expression `height`, else its `image`
    /// (relative to `base_dir`) between the heights of `height_range` (black 0, white 1 by
    /// default).
    pub fn of_terrain(
        height: Option<&str>,
        image: Option<&Path>,
        height_range: Option<[f32; 2]>,
        min: [f32; 2],
        max: [f32; 2],
        base_dir: &Path,
    ) -> Result<Self, String> {
        match (height, image) {
            (Some(e), _) => HeightField::from_expression(e, min, max),
            (None, Some(path)) => HeightField::from_image(
                &base_dir.join(path),
                height_range.unwrap_or([0.0, 1.0]),
                min,
                max,
            ),
            (None, None) => Err("a terrain needs `height` or `image`".into()),
        }
    }

    /// Compiles an expression and checks that it evaluates to a finite number over the
    /// rectangle.
    pub fn from_expression(expr: &str, min: [f32; 2], max: [f32; 2]) -> Result<Self, String> {
        let node = evalexpr::build_operator_tree::<evalexpr::DefaultNumericTypes>(expr)
            .map_err(|e| format!("cannot parse `{expr}`: {e}"))?;
        let field = HeightField::Expression(node);
        for (u, v) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)] {
            let x = min[0] + u * (max[0] - min[0]);
            let z = min[1] + v * (max[1] - min[1]);
            let y = field.try_height(x, z)?;
            if !y.is_finite() {
                return Err(format!("`{expr}` is {y} at x = {x}, z = {z}"));
            }
        }
        Ok(field)
    }

    /// Reads a greyscale PNG (any bit depth; colour is converted to luma).
    pub fn from_image(
        path: &Path,
        range: [f32; 2],
        min: [f32; 2],
        max: [f32; 2],
    ) -> Result<Self, String> {
        let img = image::open(path)
            .map_err(|e| format!("cannot read terrain image {}: {e}", path.display()))?
            .into_luma16();
        let (w, h) = img.dimensions();
        if w < 2 || h < 2 {
            return Err(format!(
                "terrain image {} is {w}x{h}: it needs at least 2x2 pixels",
                path.display()
            ));
        }
        let heights = img
            .pixels()
            .map(|p| range[0] + (range[1] - range[0]) * p.0[0] as f32 / 65535.0)
            .collect();
        Ok(HeightField::Image {
            heights,
            size: [w as usize, h as usize],
            min,
            max,
        })
    }

    fn try_height(&self, x: f32, z: f32) -> Result<f32, String> {
        match self {
            HeightField::Expression(node) => {
                use evalexpr::ContextWithMutableVariables;
                let mut ctx = evalexpr::HashMapContext::<evalexpr::DefaultNumericTypes>::new();
                ctx.set_value("x".into(), evalexpr::Value::Float(x as f64))
                    .map_err(|e| e.to_string())?;
                ctx.set_value("z".into(), evalexpr::Value::Float(z as f64))
                    .map_err(|e| e.to_string())?;
                node.eval_number_with_context(&ctx)
                    .map(|y| y as f32)
                    .map_err(|e| format!("cannot evaluate at x = {x}, z = {z}: {e}"))
            }
            HeightField::Image {
                heights,
                size,
                min,
                max,
            } => {
                let u = ((x - min[0]) / (max[0] - min[0])).clamp(0.0, 1.0) * (size[0] - 1) as f32;
                let v = ((z - min[1]) / (max[1] - min[1])).clamp(0.0, 1.0) * (size[1] - 1) as f32;
                let (i, j) = ((u as usize).min(size[0] - 2), (v as usize).min(size[1] - 2));
                let (fu, fv) = (u - i as f32, v - j as f32);
                let at = |i: usize, j: usize| heights[i + size[0] * j];
                Ok((1.0 - fv) * ((1.0 - fu) * at(i, j) + fu * at(i + 1, j))
                    + fv * ((1.0 - fu) * at(i, j + 1) + fu * at(i + 1, j + 1)))
            }
        }
    }

    /// The height at (x, z); expressions were checked when built, so failures read as NaN
    /// and are caught by the sampler.
    pub fn height(&self, x: f32, z: f32) -> f32 {
        self.try_height(x, z).unwrap_or(f32::NAN)
    }
}
