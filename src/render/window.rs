//! A window's wgpu surface showing the pictures of [`Renderer::render`] (`wavesph view`): the
//! same picture as `wavesph render` draws, colour bar and notes included, copied into the
//! swapchain's texture, so that the window, a screenshot of it and a rendered PNG are one
//! code path.
//!
//! The swapchain's format is whichever 8-bit RGBA or BGRA format the surface offers (often
//! `Bgra8UnormSrgb`, where the offscreen target is `Rgba8UnormSrgb`): the picture's sRGB
//! bytes are written into it in that format's byte order.

use super::pipeline::{scoped, Renderer};
use crate::backend::wgpu::backends;
use anyhow::{bail, Context};
use image::RgbImage;

/// The swapchain formats a picture can be copied into, in order of preference.
const FORMATS: [wgpu::TextureFormat; 4] = [
    wgpu::TextureFormat::Rgba8UnormSrgb,
    wgpu::TextureFormat::Bgra8UnormSrgb,
    wgpu::TextureFormat::Rgba8Unorm,
    wgpu::TextureFormat::Bgra8Unorm,
];

/// An instance whose surfaces are windows of `display` (an event loop's display handle, which
/// GL on Wayland needs), on the backends `WGPU_BACKEND` names (else every one).
pub fn instance(
    display: impl wgpu::rwh::HasDisplayHandle + std::fmt::Debug + Send + Sync + 'static,
) -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: backends(),
        ..wgpu::InstanceDescriptor::new_with_display_handle(Box::new(display)).with_env()
    })
}

/// A window's surface, configured for the renderer's device.
pub struct WindowSurface {
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
}

/// What became of a picture handed to [`WindowSurface::present`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    Shown,
    /// Not shown: the surface timed out or was resized since the picture was drawn; draw
    /// another.
    Again,
    /// Not shown: the window is hidden (minimised, covered); the window system asks for a
    /// picture when it shows again.
    Hidden,
}

impl WindowSurface {
    /// Configures `surface` (made by the instance `renderer` was opened on, and passed to
    /// [`Renderer::open`]) at `size` pixels; fails where it takes none of [`FORMATS`] or no
    /// copies.
    pub fn new(
        renderer: &Renderer,
        surface: wgpu::Surface<'static>,
        size: [u32; 2],
    ) -> anyhow::Result<Self> {
        let caps = surface.get_capabilities(&renderer.adapter_handle);
        let Some(format) = FORMATS.into_iter().find(|f| caps.formats.contains(f)) else {
            bail!(
                "the window's surface offers none of the 8-bit RGBA formats a picture is copied into (it has {:?})",
                caps.formats
            );
        };
        if !caps.usages.contains(wgpu::TextureUsages::COPY_DST) {
            bail!(
                "the window's surface takes no copies (its usages are {:?})",
                caps.usages
            );
        }
        let mut config = surface
            .get_default_config(&renderer.adapter_handle, 1, 1)
            .context("the window's surface is not supported by the adapter")?;
        config.usage = wgpu::TextureUsages::COPY_DST;
        config.format = format;
        config.present_mode = wgpu::PresentMode::AutoVsync;
        let mut window = Self { surface, config };
        window.resize(renderer, size)?;
        Ok(window)
    }

    /// The format of the swapchain's textures.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.config.format
    }

    /// The size the surface is configured at (pixels): the size to draw pictures at.
    pub fn size(&self) -> [u32; 2] {
        [self.config.width, self.config.height]
    }

    /// Configures the surface at `size` (the window's inner size; at least a pixel each way,
    /// and at most what the adapter draws).
    pub fn resize(&mut self, renderer: &Renderer, size: [u32; 2]) -> anyhow::Result<()> {
        let [w, h] = size.map(|s| s.clamp(1, renderer.max_size));
        self.config.width = w;
        self.config.height = h;
        scoped(&renderer.device, || {
            self.surface.configure(&renderer.device, &self.config)
        })
        .context("configuring the window's surface")
    }

    /// Shows `picture`, which must be [`Self::size`] pixels; a picture of another size (the
    /// window was resized since it was drawn) is not shown.
    pub fn present(
        &mut self,
        renderer: &Renderer,
        picture: &RgbImage,
    ) -> anyhow::Result<Presented> {
        let [w, h] = self.size();
        if picture.dimensions() != (w, h) {
            return Ok(Presented::Again);
        }
        let acquired = scoped(&renderer.device, || self.surface.get_current_texture())
            .context("acquiring the window's next texture")?;
        let texture = match acquired {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Occluded => return Ok(Presented::Hidden),
            wgpu::CurrentSurfaceTexture::Timeout => return Ok(Presented::Again),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.resize(renderer, [w, h])?;
                return Ok(Presented::Again);
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                bail!("wgpu: acquiring the window's next texture failed validation")
            }
        };
        let bytes = texel_bytes(picture, self.config.format);
        scoped(&renderer.device, || {
            renderer.queue.write_texture(
                texture.texture.as_image_copy(),
                &bytes,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * w),
                    rows_per_image: Some(h),
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
            renderer.queue.submit([]);
            renderer.queue.present(texture);
        })
        .context("showing the picture in the window")?;
        Ok(Presented::Shown)
    }
}

/// The sRGB bytes of `picture` as texels of `format`, one of [`FORMATS`]: red, green, blue
/// and an opaque alpha, or blue, green, red and alpha. An sRGB format stores the bytes as
/// they are, and a plain one is shown as sRGB by the presentation engine, so both show the
/// picture's colours.
fn texel_bytes(picture: &RgbImage, format: wgpu::TextureFormat) -> Vec<u8> {
    let bgra = matches!(
        format,
        wgpu::TextureFormat::Bgra8UnormSrgb | wgpu::TextureFormat::Bgra8Unorm
    );
    picture
        .pixels()
        .flat_map(|p| {
            let [r, g, b] = p.0;
            if bgra {
                [b, g, r, 255]
            } else {
                [r, g, b, 255]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bgra_swapchains_get_the_bytes_swapped_and_rgba_ones_as_they_are() {
        let picture = RgbImage::from_raw(2, 1, vec![10, 20, 30, 40, 50, 60]).unwrap();
        assert_eq!(
            texel_bytes(&picture, wgpu::TextureFormat::Bgra8UnormSrgb),
            [30, 20, 10, 255, 60, 50, 40, 255]
        );
        assert_eq!(
            texel_bytes(&picture, wgpu::TextureFormat::Rgba8Unorm),
            [10, 20, 30, 255, 40, 50, 60, 255]
        );
    }
}
