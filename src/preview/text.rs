//! Drawing over an [`Image`]: text in the public-domain 8×8 font of `font8x8`, scaled by an
//! integer, filled discs, thick lines (capsules) and rectangles. No anti-aliasing: the preview is
//! meant to be read, and tests find its colours exactly.

use super::Image;
use font8x8::UnicodeFonts;

/// Width in pixels of `s` at `scale` (8 px per character per scale unit).
pub fn width(s: &str, scale: u32) -> f64 {
    (s.chars().count() as u32 * 8 * scale) as f64
}

/// A mutable view of an image to draw on.
pub struct Canvas<'a> {
    img: &'a mut Image,
}

impl<'a> Canvas<'a> {
    /// Draws on `img`.
    pub fn new(img: &'a mut Image) -> Canvas<'a> {
        Canvas { img }
    }

    /// What rasterized the image under the overlay.
    pub fn backend(&self) -> &str {
        &self.img.backend
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 4]) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width && (y as u32) < self.img.height {
            let i = ((y as u32 * self.img.width + x as u32) * 4) as usize;
            self.img.rgba[i..i + 4].copy_from_slice(&c);
        }
    }

    /// A filled axis-aligned rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 4]) {
        let (x0, y0) = (x.max(0.0), y.max(0.0));
        let (x1, y1) = (
            (x + w).min(self.img.width as f64),
            (y + h).min(self.img.height as f64),
        );
        if !(x0 < x1 && y0 < y1) {
            return;
        }
        let (x, y, w, h) = (x0, y0, x1 - x0, y1 - y0);
        for py in y.round() as i64..(y + h).round() as i64 {
            for px in x.round() as i64..(x + w).round() as i64 {
                self.put(px, py, c);
            }
        }
    }

    /// A filled disc of radius `r` around (x, y).
    pub fn disc(&mut self, x: f64, y: f64, r: f64, c: [u8; 4]) {
        if !(x.abs() < 1e6 && y.abs() < 1e6) {
            return;
        }
        for py in (y - r).floor() as i64..=(y + r).ceil() as i64 {
            for px in (x - r).floor() as i64..=(x + r).ceil() as i64 {
                let (dx, dy) = (px as f64 + 0.5 - x, py as f64 + 0.5 - y);
                if dx * dx + dy * dy <= r * r {
                    self.put(px, py, c);
                }
            }
        }
    }

    /// A line of the given width from (x0, y0) to (x1, y1), with round ends.
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, width: f64, c: [u8; 4]) {
        let r = width / 2.0;
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        // Only the part inside the image is visited (a joint far outside costs nothing).
        let (w, h) = (self.img.width as f64, self.img.height as f64);
        let (lx, hx) = ((x0.min(x1) - r).max(0.0), (x0.max(x1) + r).min(w));
        let (ly, hy) = ((y0.min(y1) - r).max(0.0), (y0.max(y1) + r).min(h));
        if lx > hx || ly > hy {
            return;
        }
        for py in ly.floor() as i64..=hy.ceil() as i64 {
            for px in lx.floor() as i64..=hx.ceil() as i64 {
                let (qx, qy) = (px as f64 + 0.5, py as f64 + 0.5);
                let t = if len2 > 0.0 {
                    (((qx - x0) * dx + (qy - y0) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (qx - (x0 + t * dx), qy - (y0 + t * dy));
                if ex * ex + ey * ey <= r * r {
                    self.put(px, py, c);
                }
            }
        }
    }

    /// Text with its top-left corner at (x, y); characters the font lacks are drawn as '?'.
    pub fn text(&mut self, x: f64, y: f64, s: &str, scale: u32, c: [u8; 4]) {
        let far = 1e6; // anything beyond is off the image: draw nothing, overflow nothing
        if !(x.abs() < far && y.abs() < far) {
            return;
        }
        let (x, y) = (x.round() as i64, y.round() as i64);
        let sc = scale as i64;
        for (k, ch) in s.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS
                .get(ch)
                .or_else(|| font8x8::LATIN_FONTS.get(ch))
                .or_else(|| font8x8::BASIC_FONTS.get('?'))
                .unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        for dy in 0..sc {
                            for dx in 0..sc {
                                self.put(
                                    x + (k as i64 * 8 + col) * sc + dx,
                                    y + row as i64 * sc + dy,
                                    c,
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// Text on a dark, slightly larger box, readable over any colour.
    pub fn label(&mut self, x: f64, y: f64, s: &str, scale: u32, c: [u8; 4]) {
        let h = 8.0 * scale as f64;
        self.rect(
            x - 3.0,
            y - 2.0,
            width(s, scale) + 6.0,
            h + 4.0,
            [16, 18, 24, 255],
        );
        self.text(x, y, s, scale, c);
    }
}
