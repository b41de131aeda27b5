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

/// What a picture says about itself ([`with_header`]): a title, a legend (a swatch of each
/// colour and what it means), lines of notes (the key numbers), and a caption under each of
/// the picture's equal-width columns (its views).
#[derive(Debug, Clone, Default)]
pub struct Header<'a> {
    /// The title, in 16-pixel glyphs (8-pixel ones when it would not fit).
    pub title: String,
    /// Each colour shown and what it means, in one line.
    pub legend: Vec<([u8; 3], &'a str)>,
    /// Lines of notes under the legend, in 8-pixel glyphs.
    pub notes: Vec<String>,
    /// A caption under each column of the picture, in 16-pixel glyphs.
    pub captions: Vec<&'a str>,
}

/// `picture` (RGB, `width` × `height`) on white paper, under `header`'s title, legend and
/// notes and over its captions: the one layout of the pictures the tools write for a person
/// to read (find-measure's, find-register's). RGB, `(width, height, pixels)`.
pub fn with_header(picture: (usize, usize, &[u8]), header: &Header) -> (usize, usize, Vec<u8>) {
    let (pw, ph, body) = picture;
    let (ink, paper) = ([0u8, 0, 0], [255u8, 255, 255]);
    let (big, small) = (2, 1);
    let line = |scale: usize| label_size("x", scale).1;
    let gap = 8;
    let legend_h = if header.legend.is_empty() { 0 } else { line(small) + gap };
    let top = gap + line(big) + gap + legend_h + header.notes.len() * (line(small) + 2);
    let bottom = if header.captions.is_empty() { 0 } else { line(big) + gap };
    let (width, height) = (pw, top + ph + bottom);
    let mut px = vec![255u8; width * height * 3];
    // A title too long for the large glyphs is drawn in the small ones.
    let title_scale = if label_size(&header.title, big).0 + 2 * gap <= width { big } else { small };
    draw_label(&mut px, width, height, gap, gap, &header.title, title_scale, ink, paper);
    let mut y = gap + line(big) + gap;
    if !header.legend.is_empty() {
        let mut x = gap;
        let s = line(small);
        for (colour, text) in &header.legend {
            for yy in y..(y + s).min(height) {
                for xx in x..(x + s).min(width) {
                    px[(yy * width + xx) * 3..][..3].copy_from_slice(colour);
                }
            }
            draw_label(&mut px, width, height, x + s + 2, y, text, small, ink, paper);
            x += s + 2 + label_size(text, small).0 + 2 * gap;
        }
        y += legend_h;
    }
    for note in &header.notes {
        draw_label(&mut px, width, height, gap, y, note, small, ink, paper);
        y += line(small) + 2;
    }
    for row in 0..ph {
        let at = (top + row) * width * 3;
        px[at..at + pw * 3].copy_from_slice(&body[row * pw * 3..(row + 1) * pw * 3]);
    }
    let cell = pw / header.captions.len().max(1);
    for (k, caption) in header.captions.iter().enumerate() {
        draw_label(&mut px, width, height, k * cell + gap, top + ph, caption, big, ink, paper);
    }
    (width, height, px)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The picture is copied whole below the header, the legend's swatches are painted, and
    /// every text part inks something.
    #[test]
    fn a_header_sits_over_the_picture_and_captions_under_it() {
        let (w, h) = (300, 40);
        let body: Vec<u8> = (0..w * h * 3).map(|i| (i % 7) as u8 + 100).collect();
        let header = Header {
            title: "title".into(),
            legend: vec![([200, 10, 10], "red")],
            notes: vec!["a note".into()],
            captions: vec!["one", "two"],
        };
        let (ow, oh, px) = with_header((w, h, &body), &header);
        assert_eq!(ow, w);
        let top = oh - h - (label_size("x", 2).1 + 8);
        for y in 0..h {
            assert_eq!(&px[(top + y) * w * 3..(top + y + 1) * w * 3], &body[y * w * 3..(y + 1) * w * 3]);
        }
        assert!(px.chunks(3).filter(|p| *p == [200, 10, 10]).count() >= 12 * 12, "the swatch");
        let dark = |y0: usize, y1: usize| {
            (y0..y1).any(|y| px[y * w * 3..(y + 1) * w * 3].chunks(3).any(|p| p == [0, 0, 0]))
        };
        assert!(dark(0, top) && dark(top + h, oh), "text above and below");
    }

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
