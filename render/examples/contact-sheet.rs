//! Tiles PNGs into one contact sheet (scripts/contact-sheet drives it):
//! `contact-sheet OUT.png COLUMNS THUMB_WIDTH IN.png...`
use image::{RgbImage, imageops};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [out, cols, width, inputs @ ..] = args.as_slice() else {
        return Err("usage: contact-sheet OUT.png COLUMNS THUMB_WIDTH IN.png...".into());
    };
    let (cols, width): (u32, u32) = (cols.parse()?, width.parse()?);
    let thumbs: Vec<RgbImage> = inputs
        .iter()
        .map(|p| {
            let img = image::open(p)?.into_rgb8();
            let h = (u64::from(img.height()) * u64::from(width) / u64::from(img.width())) as u32;
            Ok(imageops::resize(&img, width, h, imageops::FilterType::Triangle))
        })
        .collect::<Result<_, image::ImageError>>()?;
    let row_h = thumbs.iter().map(|t| t.height()).max().unwrap_or(0);
    let rows = (thumbs.len() as u32).div_ceil(cols);
    let gap = 4;
    let mut sheet =
        RgbImage::from_pixel(cols * (width + gap) - gap, rows * (row_h + gap) - gap, image::Rgb([255, 255, 255]));
    for (i, t) in thumbs.iter().enumerate() {
        let (c, r) = (i as u32 % cols, i as u32 / cols);
        imageops::overlay(&mut sheet, t, i64::from(c * (width + gap)), i64::from(r * (row_h + gap)));
    }
    sheet.save(out)?;
    Ok(())
}
