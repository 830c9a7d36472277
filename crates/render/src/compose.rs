//! Frame composition: two views side by side, as the paper's Fig. 5 shows the two halves of a fly-over.

use image::RgbImage;

use crate::RenderError;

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

// --- Rebuilding an image from its parts (for the pipeline's cache) ---

/// An image of `width` × `height` pixels from its RGB bytes, row-major from the top-left (as
/// `Image::as_raw` gives them); fails unless there are exactly three bytes per pixel.
pub fn image_from_rgb(width: u32, height: u32, rgb: Vec<u8>) -> Result<Image, RenderError> {
    let given = rgb.len();
    let wrong_length = || RenderError::ImageLength { width, height, given };
    let needed = (width as usize).checked_mul(height as usize).and_then(|n| n.checked_mul(3));
    if needed != Some(given) {
        return Err(wrong_length());
    }
    Image::from_raw(width, height, rgb).ok_or_else(wrong_length)
}

/// Copies `src` into `dst` with its top-left corner at `(x0, y0)`; `dst` must be large enough.
fn paste(dst: &mut Image, src: &Image, x0: u32, y0: u32) {
    for (x, y, pixel) in src.enumerate_pixels() {
        dst.put_pixel(x0 + x, y0 + y, *pixel);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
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

    #[test]
    fn an_image_rebuilt_from_its_bytes_is_the_same_and_a_wrong_length_is_refused() {
        let image = Image::from_fn(3, 2, |x, y| Rgb([x as u8, y as u8, 7]));
        assert_eq!(image_from_rgb(3, 2, image.as_raw().clone()), Ok(image.clone()));
        for (w, h, len) in [(3, 2, 17), (3, 2, 19), (2, 3, 12), (u32::MAX, u32::MAX, 0)] {
            let err = image_from_rgb(w, h, vec![0; len]).unwrap_err();
            assert_eq!(err, RenderError::ImageLength { width: w, height: h, given: len });
        }
        assert!(image_from_rgb(0, 5, Vec::new()).is_ok(), "an empty image has no bytes");
    }
}
