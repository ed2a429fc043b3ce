//! Decoding a chart to look at its pixels: the plot tests' and research's chart tests' helpers.

use std::path::Path;

/// Width, height and RGB pixels of a PNG.
pub fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let step = info.color_type.samples();
    let px = buf[..info.buffer_size()].chunks(step).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width, info.height, px)
}

/// Share of pixels close to `rgb`, in the rows from `top` to `bottom` (fractions of height).
pub fn share(px: &[[u8; 3]], (w, h): (u32, u32), rgb: [u8; 3], top: f64, bottom: f64) -> f64 {
    let rows = (top * h as f64) as usize..(bottom * h as f64) as usize;
    let n = rows.len() * w as usize;
    let near = rows
        .flat_map(|r| px[r * w as usize..(r + 1) * w as usize].iter())
        .filter(|p| p.iter().zip(rgb).all(|(a, b)| (*a as i32 - b as i32).abs() <= 12))
        .count();
    near as f64 / n as f64
}
