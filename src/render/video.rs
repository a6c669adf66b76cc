//! Animated GIFs of episodes: an episode [`Observer`] that draws every step
//! with a [`Renderer`] and appends it to a GIF, written atomically at the end.
//!
//! Frames hold few colours (the background, one per body, joints, arrows),
//! so each is encoded with its own exact palette; a frame with more than 256
//! colours falls back to NeuQuant quantisation.

use std::collections::HashMap;
use std::path::Path;

use super::Renderer;
use crate::episode::{Episode, Observer, StepView};
use crate::plant::Env;

/// Most frames one GIF holds (a 500-step episode is 500): a bound on memory.
pub const MAX_FRAMES: usize = 100_000;

/// Draws every reset and step into GIF frames.
pub struct GifRecorder {
    renderer: Renderer,
    bytes: Vec<u8>,
    encoder: Option<::gif::Encoder<Vec<u8>>>,
    /// Frame delay in hundredths of a second (GIF's unit).
    delay: u16,
    frames: usize,
    error: Option<String>,
}

impl GifRecorder {
    /// A GIF of `renderer`'s frames at `fps` frames per second (GIF rounds the
    /// delay to 1/100 s; the plant's own `1/dt` is the real-time rate).
    pub fn new(renderer: Renderer, fps: f64) -> anyhow::Result<Self> {
        if !(fps.is_finite() && fps > 0.0 && fps <= 100.0) {
            anyhow::bail!("frames per second must be in (0, 100], got {fps}");
        }
        let (w, h) = (renderer.width(), renderer.height());
        if w > u32::from(u16::MAX) || h > u32::from(u16::MAX) {
            anyhow::bail!("a GIF frame is at most 65535 pixels a side");
        }
        let mut encoder = ::gif::Encoder::new(Vec::new(), w as u16, h as u16, &[])?;
        encoder.set_repeat(::gif::Repeat::Infinite)?;
        Ok(GifRecorder {
            renderer,
            bytes: Vec::new(),
            encoder: Some(encoder),
            delay: (100.0 / fps).round().clamp(1.0, 65535.0) as u16,
            frames: 0,
            error: None,
        })
    }

    /// Frames so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    fn add(&mut self, env: &mut Env) {
        if self.error.is_some() || self.frames >= MAX_FRAMES {
            return;
        }
        let (w, h) = (self.renderer.width() as u16, self.renderer.height() as u16);
        let delay = self.delay;
        let result = self.renderer.draw(env).and_then(|rgb| {
            let mut frame =
                indexed(w, h, rgb).unwrap_or_else(|| ::gif::Frame::from_rgb_speed(w, h, rgb, 10));
            frame.delay = delay;
            let enc = self.encoder.as_mut().expect("encoder until finish");
            enc.write_frame(&frame).map_err(anyhow::Error::from)
        });
        match result {
            Ok(()) => self.frames += 1,
            Err(e) => self.error = Some(format!("{e:#}")),
        }
    }

    /// Ends the GIF and writes it to `path` atomically; returns its size in bytes.
    pub fn save(mut self, path: &Path) -> anyhow::Result<u64> {
        if let Some(e) = self.error.take() {
            anyhow::bail!("cannot draw the GIF {}: {e}", path.display());
        }
        let enc = self.encoder.take().expect("encoder until finish");
        self.bytes = enc.into_inner()?;
        crate::io::write_atomic(path, &self.bytes)?;
        Ok(self.bytes.len() as u64)
    }
}

/// The frame with its own exact palette, or `None` past 256 colours.
fn indexed(w: u16, h: u16, rgb: &[u8]) -> Option<::gif::Frame<'static>> {
    let mut palette: Vec<u8> = Vec::new();
    let mut index: HashMap<[u8; 3], u8> = HashMap::new();
    let mut pixels = Vec::with_capacity(rgb.len() / 3);
    let mut last: Option<([u8; 3], u8)> = None;
    for p in rgb.chunks_exact(3) {
        let c = [p[0], p[1], p[2]];
        // Runs of one colour are the common case: skip the map for them.
        let i = match last {
            Some((lc, li)) if lc == c => li,
            _ => {
                let i = match index.get(&c) {
                    Some(i) => *i,
                    None => {
                        if index.len() == 256 {
                            return None;
                        }
                        let i = index.len() as u8;
                        index.insert(c, i);
                        palette.extend_from_slice(&c);
                        i
                    }
                };
                last = Some((c, i));
                i
            }
        };
        pixels.push(i);
    }
    let mut f = ::gif::Frame::from_palette_pixels(w, h, pixels, palette, None);
    f.dispose = ::gif::DisposalMethod::Keep;
    Some(f)
}

impl Observer for GifRecorder {
    fn on_reset(&mut self, env: &mut Env) {
        self.add(env);
    }
    fn on_step(&mut self, env: &mut Env, _step: &StepView) {
        self.add(env);
    }
    fn on_end(&mut self, _env: &mut Env, _episode: &Episode) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Backend, spec};
    use std::sync::Arc;

    #[test]
    fn a_gif_holds_one_frame_per_reset_and_step_and_decodes() {
        let s = Arc::new(spec::resolve("cartpole").unwrap());
        let mut env = Env::new(s.clone(), Backend::Rapier, &Default::default()).unwrap();
        let r = Renderer::new(&s, Backend::Rapier, 64, 48).unwrap();
        let mut g = GifRecorder::new(r, 50.0).unwrap();
        env.reset(1);
        g.on_reset(&mut env);
        for _ in 0..5 {
            env.advance(1).unwrap();
            g.add(&mut env);
        }
        assert_eq!(g.frames(), 6);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.gif");
        let n = g.save(&p).unwrap();
        assert!(n > 0);
        let mut d = ::gif::DecodeOptions::new();
        d.set_color_output(::gif::ColorOutput::RGBA);
        let mut dec = d.read_info(std::fs::File::open(&p).unwrap()).unwrap();
        let mut count = 0;
        while let Some(f) = dec.read_next_frame().unwrap() {
            assert_eq!((f.width, f.height), (64, 48));
            count += 1;
        }
        assert_eq!(count, 6);
        assert!(
            GifRecorder::new(Renderer::new(&s, Backend::Rapier, 64, 48).unwrap(), 0.0).is_err()
        );
    }
}
