//! Labels on pictures: scan IDs on contact sheets, view angles, a view's IoU on an overlay.
//!
//! Drawn with the public-domain 8×8 bitmap glyphs of the `font8x8` crate: labels are a few
//! short lines of ASCII, which need no font file, no glyph rasteriser and no system fonts
//! (a headless cluster node has none).

use font8x8::UnicodeFonts;

/// The glyph size of the font, in font pixels.
const GLYPH: usize = 8;

/// The size (width, height) in pixels of `text` drawn at `scale` with its padding.
pub fn label_size(text: &str, scale: usize) -> (usize, usize) {
    let pad = 2 * scale;
    (text.chars().count() * GLYPH * scale + 2 * pad, GLYPH * scale + 2 * pad)
}

/// Draws `text` into the RGB 8-bit picture `px` (`width` × `height`, row-major) with its
/// top-left corner at (`x`, `y`): each font pixel a `scale`² block in `ink`, on a box of
/// `paper` (padded by 2·`scale`) so that it reads over any picture. Clipped at the edges;
/// a character without a glyph is drawn as `?`.
#[allow(clippy::too_many_arguments)]
pub fn draw_label(
    px: &mut [u8],
    width: usize,
    height: usize,
    x: usize,
    y: usize,
    text: &str,
    scale: usize,
    ink: [u8; 3],
    paper: [u8; 3],
) {
    assert_eq!(px.len(), width * height * 3, "draw_label: an RGB picture of width × height");
    let scale = scale.max(1);
    let pad = 2 * scale;
    let (w, h) = label_size(text, scale);
    let mut put = |xx: usize, yy: usize, c: [u8; 3]| {
        if xx < width && yy < height {
            let i = (yy * width + xx) * 3;
            px[i..i + 3].copy_from_slice(&c);
        }
    };
    for yy in y..y + h {
        for xx in x..x + w {
            put(xx, yy, paper);
        }
    }
    for (k, ch) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS.get(ch).or_else(|| font8x8::BASIC_FONTS.get('?')).unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..GLYPH {
                // Bit 0 is the leftmost pixel of the row.
                if bits >> col & 1 == 1 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let gx = x + pad + (k * GLYPH + col) * scale + dx;
                            let gy = y + pad + row * scale + dy;
                            put(gx, gy, ink);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An 'I' drawn at scale 1 inks its font8x8 column pattern and nothing outside the box;
    /// text off the edge is clipped, not a panic.
    #[test]
    fn a_label_inks_its_glyphs_inside_its_box() {
        let (w, h) = (40, 20);
        let mut px = vec![100u8; w * h * 3];
        draw_label(&mut px, w, h, 1, 1, "I", 1, [0, 0, 0], [255, 255, 255]);
        let (bw, bh) = label_size("I", 1);
        assert_eq!((bw, bh), (12, 12));
        let at = |x: usize, y: usize| px[(y * w + x) * 3];
        let glyph = font8x8::BASIC_FONTS.get('I').unwrap();
        let mut inked = 0;
        for yy in 0..h {
            for xx in 0..w {
                let inside = (1..1 + bw).contains(&xx) && (1..1 + bh).contains(&yy);
                if !inside {
                    assert_eq!(at(xx, yy), 100, "({xx}, {yy}) outside the box");
                    continue;
                }
                let (gx, gy) = (xx as isize - 3, yy as isize - 3);
                let on = (0..8).contains(&gx) && (0..8).contains(&gy) && glyph[gy as usize] >> gx & 1 == 1;
                assert_eq!(at(xx, yy), if on { 0 } else { 255 }, "({xx}, {yy})");
                inked += on as usize;
            }
        }
        assert!(inked > 8, "{inked} pixels inked");
        draw_label(&mut px, w, h, 35, 15, "clipped", 2, [0, 0, 0], [255, 255, 255]);
    }
}
