//! PNG input of RGB images and PNG output for rendered images (8-bit grey or RGB, 16-bit grey for depth) and contact
//! sheets, so the tools need no image crate of their own.

use crate::error::{Error, Result};
use std::path::Path;

fn check(len: usize, width: usize, height: usize, channels: usize, path: &Path) -> Result<()> {
    if len != width * height * channels || width == 0 || height == 0 {
        return Err(Error::invalid_argument(format!(
            "{len} values do not make a {width}×{height}×{channels} image"
        ))
        .with_path(path));
    }
    Ok(())
}

fn saved(r: image::ImageResult<()>, path: &Path) -> Result<()> {
    r.map_err(|e| Error::invalid_data(format!("cannot write PNG: {e}")).with_path(path).with_source(e))
}

/// Reads an image (PNG or any format the `image` crate reads) as RGB values in [0, 1]:
/// width, height and W×H×3 values, row-major from the top left.
pub fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<f64>)> {
    let img = image::open(path)
        .map_err(|e| {
            Error::parse(format!("cannot read the image: {e}"))
                .with_path(path)
                .with_fix("give an RGB PNG, named 000.png, 001.png, … like the masks")
        })?
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok((w, h, img.as_raw().iter().map(|&v| v as f64 / 255.0).collect()))
}

/// Writes 8-bit grey (`channels` 1) or RGB (`channels` 3) pixels, row-major from the top
/// left, as PNG (whatever `path`'s extension).
pub fn write_png8(path: &Path, width: usize, height: usize, channels: usize, data: &[u8]) -> Result<()> {
    check(data.len(), width, height, channels, path)?;
    let color = match channels {
        1 => image::ExtendedColorType::L8,
        3 => image::ExtendedColorType::Rgb8,
        c => {
            return Err(
                Error::invalid_argument(format!("an 8-bit PNG has 1 or 3 channels, not {c}")).with_path(path)
            )
        }
    };
    saved(
        image::save_buffer_with_format(
            path,
            data,
            width as u32,
            height as u32,
            color,
            image::ImageFormat::Png,
        ),
        path,
    )
}

/// Writes 16-bit grey pixels as PNG.
pub fn write_png16(path: &Path, width: usize, height: usize, data: &[u16]) -> Result<()> {
    check(data.len(), width, height, 1, path)?;
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        width as u32,
        height as u32,
        data.to_vec(),
    )
    .expect("size checked");
    saved(img.save_with_format(path, image::ImageFormat::Png), path)
}

/// Writes a view as [`super::Image::png`] encoded it.
pub fn write_encoded(path: &Path, image: &super::view::Encoded) -> Result<()> {
    match image {
        super::view::Encoded::Png8(w, h, c, px) => write_png8(path, *w, *h, *c, px),
        super::view::Encoded::Png16(w, h, d) => write_png16(path, *w, *h, d),
    }
}

/// Lays RGB 8-bit views (`(width, height, pixels)`) out in a grid of ⌈√n⌉ columns, each
/// cell as large as the largest view, white between: returns `(width, height, pixels)`.
pub fn contact_sheet(views: &[(usize, usize, Vec<u8>)]) -> (usize, usize, Vec<u8>) {
    let n = views.len().max(1);
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let cw = views.iter().map(|v| v.0).max().unwrap_or(1);
    let ch = views.iter().map(|v| v.1).max().unwrap_or(1);
    let (w, h) = (cw * cols, ch * rows);
    let mut out = vec![255u8; w * h * 3];
    for (k, (vw, vh, px)) in views.iter().enumerate() {
        let (x0, y0) = ((k % cols) * cw, (k / cols) * ch);
        for y in 0..*vh {
            let src = &px[y * vw * 3..(y + 1) * vw * 3];
            let at = ((y0 + y) * w + x0) * 3;
            out[at..at + vw * 3].copy_from_slice(src);
        }
    }
    (w, h, out)
}

/// [`contact_sheet`] with `labels[k]` (a scan ID, a view angle, an IoU) in the top-left
/// corner of view `k`'s cell, black on white: 16-pixel glyphs in cells 256 pixels wide or
/// more, else 8-pixel ones. Extra labels are ignored; views without one go unlabelled.
pub fn labelled_sheet(views: &[(usize, usize, Vec<u8>)], labels: &[String]) -> (usize, usize, Vec<u8>) {
    let (w, h, mut px) = contact_sheet(views);
    let n = views.len().max(1);
    let cols = (n as f64).sqrt().ceil() as usize;
    let cw = views.iter().map(|v| v.0).max().unwrap_or(1);
    let ch = views.iter().map(|v| v.1).max().unwrap_or(1);
    let scale = if cw >= 256 { 2 } else { 1 };
    for (k, label) in labels.iter().enumerate().take(views.len()) {
        let (x0, y0) = ((k % cols) * cw, (k / cols) * ch);
        super::text::draw_label(
            &mut px,
            w,
            h,
            x0 + scale,
            y0 + scale,
            label,
            scale,
            [0, 0, 0],
            [255, 255, 255],
        );
    }
    (w, h, px)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_places_views_in_a_grid() {
        let v = |c: u8| (2, 1, vec![c; 6]);
        let (w, h, px) = contact_sheet(&[v(0), v(1), v(2)]);
        assert_eq!((w, h), (4, 2));
        assert_eq!(&px[0..12], &[0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1]);
        assert_eq!(&px[12..18], &[2; 6]);
        assert_eq!(&px[18..24], &[255; 6]);
    }

    #[test]
    fn png_round_trips() {
        let dir = std::env::temp_dir().join(format!("find-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("d.png");
        write_png16(&p, 3, 2, &[0, 1, 2, 60000, 4, 5]).unwrap();
        let img = image::open(&p).unwrap().into_luma16();
        assert_eq!(img.into_raw(), vec![0, 1, 2, 60000, 4, 5]);
        assert!(write_png8(&p, 3, 2, 3, &[0; 5]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Labels change only their boxes in the cells' top-left corners, and ink them.
    #[test]
    fn labelled_sheet_writes_each_label_in_its_cell() {
        let v = |c: u8| (64, 40, vec![c; 64 * 40 * 3]);
        let views = [v(90), v(120), v(150)];
        let (w, h, plain) = contact_sheet(&views);
        let labels = ["0001-A".to_string(), "b".to_string()];
        let (w2, h2, px) = labelled_sheet(&views, &labels);
        assert_eq!((w, h), (w2, h2));
        let cols = 2;
        for (k, label) in labels.iter().enumerate() {
            let (x0, y0) = ((k % cols) * 64 + 1, (k / cols) * 40 + 1);
            let (bw, bh) = super::super::text::label_size(label, 1);
            let mut ink = 0;
            for y in y0..y0 + bh {
                for x in x0..x0 + bw {
                    ink += (px[(y * w + x) * 3] == 0) as usize;
                }
            }
            assert!(ink > 5 * label.len(), "label {k}: {ink} ink pixels");
        }
        let changed = (0..w * h).filter(|&i| px[3 * i] != plain[3 * i]).count();
        let boxes: usize = labels
            .iter()
            .map(|l| {
                let (bw, bh) = super::super::text::label_size(l, 1);
                bw * bh
            })
            .sum();
        assert!(changed > 0 && changed <= boxes, "{changed} pixels changed, boxes {boxes}");
    }
}
