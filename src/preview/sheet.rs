//! Contact sheets: tiles in a grid on white, a caption under each.

use super::PreviewError;
use super::font::{ADVANCE, LINE_H, draw_text, text_width};
use super::image::{Image, MAX_IMAGE_SIDE};

/// Pixels around the sheet and between cells.
pub const SHEET_MARGIN: u32 = 8;
/// Pixels between a tile and its caption.
pub const CAPTION_GAP: u32 = 4;
/// Captions wrap onto at most this many lines; longer ones end in "...".
pub const MAX_CAPTION_LINES: usize = 2;
/// Most columns chosen automatically.
pub const MAX_AUTO_COLUMNS: usize = 8;

const SHEET_BACKGROUND: [u8; 3] = [255, 255, 255];
const CAPTION_COLOUR: [u8; 3] = [40, 40, 48];

/// The number of columns used for `n` tiles when none is asked for:
/// `ceil(sqrt(n))`, at most [`MAX_AUTO_COLUMNS`].
pub fn auto_columns(n: usize) -> usize {
    let mut c = 1;
    while c * c < n {
        c += 1;
    }
    c.min(MAX_AUTO_COLUMNS)
}

/// The caption's font scale for tiles `cell_w` pixels wide: 1 up to 191 px, 2 from 192
/// px (a 256 px tile fits 21 characters a line), 3 from 448 px.
pub fn caption_scale(cell_w: u32) -> u32 {
    ((cell_w + 64) / 256 + 1).min(3)
}

/// Lays out `tiles` row by row in `columns` columns (0 = [`auto_columns`]; more
/// columns than tiles are dropped), each tile centred in a cell as large as the
/// largest tile, its caption centred underneath in the built-in font (wrapped onto up
/// to [`MAX_CAPTION_LINES`] lines), on a white background with [`SHEET_MARGIN`] pixels
/// around and between cells.
///
/// The sheet is `M + C·(w + M)` wide and `M + R·(h + c + M)` tall, for margin `M`,
/// `C` columns, `R` rows, cell `w × h` and caption height `c` (0 when every caption is
/// empty, else `CAPTION_GAP + lines · 11 · scale`, see [`caption_scale`]).
/// Fails when there are no tiles, a tile is malformed, or the sheet would be too large.
pub fn contact_sheet(tiles: &[(Image, String)], columns: usize) -> Result<Image, PreviewError> {
    if tiles.is_empty() {
        return Err(PreviewError::BadImage(
            "a contact sheet needs at least one tile".into(),
        ));
    }
    for (img, name) in tiles {
        img.validate()
            .map_err(|e| PreviewError::BadImage(format!("tile {name:?}: {e}")))?;
    }
    let n = tiles.len();
    let cols = if columns == 0 {
        auto_columns(n)
    } else {
        columns.min(n)
    };
    let rows = n.div_ceil(cols);
    let cell_w = tiles.iter().map(|t| t.0.width).max().unwrap_or(1);
    let cell_h = tiles.iter().map(|t| t.0.height).max().unwrap_or(1);
    let scale = caption_scale(cell_w);
    let per_line = ((cell_w / scale + 1) / ADVANCE).max(1) as usize;
    let captions: Vec<Vec<String>> = tiles.iter().map(|t| wrap(&t.1, per_line)).collect();
    let lines = captions.iter().map(|c| c.len()).max().unwrap_or(0) as u32;
    let caption_h = if lines == 0 {
        0
    } else {
        CAPTION_GAP + lines * LINE_H * scale
    };

    let m = SHEET_MARGIN as u64;
    let width = m + cols as u64 * (cell_w as u64 + m);
    let height = m + rows as u64 * ((cell_h + caption_h) as u64 + m);
    if width > MAX_IMAGE_SIDE as u64 || height > MAX_IMAGE_SIDE as u64 {
        return Err(PreviewError::BadImage(format!(
            "a sheet of {n} tiles in {cols} columns would be {width}x{height} pixels, over \
             {MAX_IMAGE_SIDE}; use other columns, smaller tiles or fewer inputs"
        )));
    }
    let mut sheet = Image::new(width as u32, height as u32, SHEET_BACKGROUND)?;
    for (k, ((img, _), caption)) in tiles.iter().zip(&captions).enumerate() {
        let (col, row) = ((k % cols) as u32, (k / cols) as u32);
        let cx = SHEET_MARGIN + col * (cell_w + SHEET_MARGIN);
        let cy = SHEET_MARGIN + row * (cell_h + caption_h + SHEET_MARGIN);
        sheet.blit(
            img,
            cx + (cell_w - img.width) / 2,
            cy + (cell_h - img.height) / 2,
        );
        for (l, line) in caption.iter().enumerate() {
            let tw = text_width(line, scale).min(cell_w);
            let ty = cy + cell_h + CAPTION_GAP + l as u32 * LINE_H * scale;
            draw_text(
                &mut sheet,
                cx + (cell_w - tw) / 2,
                ty,
                line,
                scale,
                CAPTION_COLOUR,
            );
        }
    }
    Ok(sheet)
}

/// Splits a caption into lines of at most `per_line` characters, preferring to break
/// after `/`, `_`, `-`, `.` or a space in the second half of a line; at most
/// [`MAX_CAPTION_LINES`] lines, the last ending in "..." when text was cut. Control
/// characters become spaces.
fn wrap(text: &str, per_line: usize) -> Vec<String> {
    let chars: Vec<char> = text
        .trim()
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    let mut lines = Vec::new();
    let mut start = 0;
    while start < chars.len() {
        let rest = chars.len() - start;
        if lines.len() + 1 == MAX_CAPTION_LINES && rest > per_line {
            let keep = per_line.saturating_sub(3);
            let mut s: String = chars[start..start + keep].iter().collect();
            s.push_str(&"..."[..per_line.min(3)]);
            lines.push(s);
            break;
        }
        let mut end = (start + per_line).min(chars.len());
        if end < chars.len()
            && let Some(b) = (start + per_line / 2..end)
                .rev()
                .find(|&i| matches!(chars[i], '/' | '_' | '-' | '.' | ' '))
        {
            end = b + 1;
        }
        let line: String = chars[start..end].iter().collect();
        lines.push(line.trim_end().to_string());
        start = end;
        while start < chars.len() && chars[start] == ' ' {
            start += 1;
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tile(w: u32, h: u32, c: u8) -> Image {
        Image::new(w, h, [c, c, c]).unwrap()
    }

    #[test]
    fn sheet_has_the_documented_size_and_places_tiles() {
        let tiles: Vec<(Image, String)> = (0..5)
            .map(|i| (tile(64, 48, 100 + i as u8), format!("t{i}")))
            .collect();
        let s = contact_sheet(&tiles, 3).unwrap();
        // Scale 1 at 64 px, one caption line of 11 px.
        let cap = CAPTION_GAP + LINE_H;
        assert_eq!(s.width, 8 + 3 * (64 + 8));
        assert_eq!(s.height, 8 + 2 * (48 + cap + 8));
        // Tile 4 is in row 1, column 1.
        let (x, y) = (8 + 72 + 10, 8 + (48 + cap + 8) + 10);
        assert_eq!(s.pixel(x, y), Some([104; 3]));
        // Empty last cell and margins stay white.
        assert_eq!(s.pixel(8 + 2 * 72 + 30, y), Some([255; 3]));
        assert_eq!(s.pixel(3, 3), Some([255; 3]));
        // Captions are drawn below tiles: dark pixels in the caption band.
        let band = (0..s.width).flat_map(|x| (56..56 + cap).map(move |y| (x, y)));
        let dark = band
            .filter(|&(x, y)| s.pixel(x, y).unwrap()[0] < 100)
            .count();
        assert!(dark > 10, "{dark}");
        // Auto columns: ceil(sqrt(5)) = 3; asking for more columns than tiles drops them.
        assert_eq!(contact_sheet(&tiles, 0).unwrap().width, s.width);
        assert_eq!(contact_sheet(&tiles[..2], 6).unwrap().width, 8 + 2 * 72);
    }

    #[test]
    fn empty_captions_take_no_space_and_mixed_sizes_centre() {
        let tiles = vec![
            (tile(10, 10, 0), String::new()),
            (tile(20, 30, 50), String::new()),
        ];
        let s = contact_sheet(&tiles, 2).unwrap();
        assert_eq!((s.width, s.height), (8 + 2 * 28, 8 + 38));
        // The small tile is centred in its 20×30 cell.
        assert_eq!(s.pixel(8 + 5, 8 + 10), Some([0; 3]));
        assert_eq!(s.pixel(8 + 4, 8 + 10), Some([255; 3]));
        assert!(contact_sheet(&[], 2).is_err());
        let bad = vec![(
            Image {
                width: 3,
                height: 3,
                rgb: vec![],
            },
            "x".to_string(),
        )];
        assert!(
            contact_sheet(&bad, 1)
                .unwrap_err()
                .to_string()
                .contains("\"x\"")
        );
        let many: Vec<(Image, String)> = (0..200)
            .map(|_| (tile(256, 256, 0), String::new()))
            .collect();
        assert!(contact_sheet(&many, 1).is_err());
    }

    #[test]
    fn captions_wrap_and_truncate() {
        assert_eq!(wrap("chair/model_0001", 30), vec!["chair/model_0001"]);
        assert_eq!(wrap("chair/model_0001", 10), vec!["chair/", "model_0001"]);
        assert_eq!(
            wrap("abcdefghijklmnopqrstuvwxyz", 10),
            vec!["abcdefghij", "klmnopq..."]
        );
        assert!(wrap("   ", 10).is_empty());
        assert_eq!(wrap("a\nb", 10), vec!["a b"]);
        assert_eq!(auto_columns(1), 1);
        assert_eq!(auto_columns(10), 4);
        assert_eq!(auto_columns(1000), 8);
        assert_eq!(caption_scale(256), 2);
        assert_eq!(caption_scale(64), 1);
    }
}
