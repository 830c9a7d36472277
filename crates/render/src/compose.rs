//! Frame composition: two views side by side, as the paper's Fig. 5 shows the two halves of a fly-over.

use image::RgbImage;

/// An 8-bit RGB image (row-major, `y` downwards), the output of shading and composition.
pub type Image = RgbImage;

/// `left` and `right` next to each other: width is the sum, height the larger of the two; the shorter
/// image is centred vertically on black. For a fly-over frame: half 1 on the left, half 2 on the right.
pub fn side_by_side(left: &Image, right: &Image) -> Image {
    let height = left.height().max(right.height());
    let mut out = Image::new(left.width() + right.width(), height);
    paste(&mut out, left, 0, (height - left.height()) / 2);
    paste(&mut out, right, left.width(), (height - right.height()) / 2);
    out
}

/// Copies `src` into `dst` with its top-left corner at `(x0, y0)`; `dst` must be large enough.
fn paste(dst: &mut Image, src: &Image, x0: u32, y0: u32) {
    for (x, y, pixel) in src.enumerate_pixels() {
        dst.put_pixel(x0 + x, y0 + y, *pixel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn places_left_and_right_and_centres_the_shorter() {
        let left = Image::from_pixel(3, 4, Rgb([10, 20, 30]));
        let right = Image::from_pixel(2, 2, Rgb([200, 100, 0]));
        let both = side_by_side(&left, &right);
        assert_eq!(both.dimensions(), (5, 4));
        assert_eq!(both.get_pixel(0, 0), &Rgb([10, 20, 30]));
        assert_eq!(both.get_pixel(2, 3), &Rgb([10, 20, 30]));
        assert_eq!(both.get_pixel(3, 0), &Rgb([0, 0, 0]), "above the shorter image");
        assert_eq!(both.get_pixel(4, 1), &Rgb([200, 100, 0]));
        assert_eq!(both.get_pixel(3, 2), &Rgb([200, 100, 0]));
        assert_eq!(both.get_pixel(3, 3), &Rgb([0, 0, 0]), "below the shorter image");
    }
}
