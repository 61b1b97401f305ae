//! Which parts of a frame were drawn on since it was started from a kept layer, in tiles,
//! so that the next frame copies back only those ([`crate::Renderer::restore`]).

/// Tile side, pixels.
const TILE: usize = 16;

/// The tiles of a `width x height` frame that were written, one flag each.
#[derive(Debug, Default)]
pub(crate) struct Tiles {
    width: usize,
    height: usize,
    cols: usize,
    marked: Vec<bool>,
}

impl Tiles {
    /// No tile marked, for a `width x height` frame (pixels).
    pub(crate) fn new(width: usize, height: usize) -> Tiles {
        let cols = width.div_ceil(TILE);
        Tiles {
            width,
            height,
            cols,
            marked: vec![false; cols * height.div_ceil(TILE)],
        }
    }

    /// Marks the tiles the pixels `[x0, y0, x1, y1)` fall in.
    pub(crate) fn mark_rect(&mut self, [x0, y0, x1, y1]: [usize; 4]) {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        for ty in y0 / TILE..=(y1 - 1) / TILE {
            let row = ty * self.cols;
            self.marked[row + x0 / TILE..=row + (x1 - 1) / TILE].fill(true);
        }
    }

    /// Marks the tile of pixel index `k` (row-major).
    pub(crate) fn mark_pixel(&mut self, k: usize) {
        let (x, y) = (k % self.width, k / self.width);
        if y < self.height {
            self.marked[(y / TILE) * self.cols + x / TILE] = true;
        }
    }

    /// Copies the marked tiles of `from_color` / `from_depth` (RGBA bytes, depth per pixel,
    /// the frame's size) into `color` / `depth`, a run of neighbouring tiles at a time, and
    /// unmarks every tile.
    pub(crate) fn copy_back(
        &mut self,
        color: &mut [u8],
        depth: &mut [f32],
        from_color: &[u8],
        from_depth: &[f32],
    ) {
        let w = self.width;
        for (ty, row) in self.marked.chunks_mut(self.cols).enumerate() {
            let mut tx = 0;
            while tx < row.len() {
                if !row[tx] {
                    tx += 1;
                    continue;
                }
                let start = tx;
                while tx < row.len() && row[tx] {
                    row[tx] = false;
                    tx += 1;
                }
                let (x0, x1) = (start * TILE, (tx * TILE).min(w));
                for y in ty * TILE..((ty + 1) * TILE).min(self.height) {
                    let (a, b) = (y * w + x0, y * w + x1);
                    color[a * 4..b * 4].copy_from_slice(&from_color[a * 4..b * 4]);
                    depth[a..b].copy_from_slice(&from_depth[a..b]);
                }
            }
        }
    }

    /// Unmarks every tile.
    pub(crate) fn clear(&mut self) {
        self.marked.fill(false);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marked_tiles_and_only_they_are_copied_back() {
        let (w, h) = (40, 35);
        let from_color: Vec<u8> = (0..w * h * 4).map(|i| (i % 250 + 1) as u8).collect();
        let from_depth: Vec<f32> = (0..w * h).map(|i| i as f32).collect();
        let mut tiles = Tiles::new(w, h);
        tiles.mark_rect([17, 3, 20, 4]); // tile (1, 0)
        tiles.mark_pixel(34 * w + 39); // the last, partial tile (2, 2)
        tiles.mark_rect([5, 5, 5, 9]); // empty: nothing
        let mut color = vec![0u8; w * h * 4];
        let mut depth = vec![-1.0f32; w * h];
        tiles.copy_back(&mut color, &mut depth, &from_color, &from_depth);
        for y in 0..h {
            for x in 0..w {
                let k = y * w + x;
                let copied = (x / TILE, y / TILE) == (1, 0) || (x / TILE, y / TILE) == (2, 2);
                assert_eq!(depth[k] == from_depth[k], copied, "pixel ({x}, {y})");
                assert_eq!(
                    color[k * 4..k * 4 + 4] == from_color[k * 4..k * 4 + 4],
                    copied
                );
            }
        }
        // copying unmarked them all
        depth.fill(-1.0);
        tiles.copy_back(&mut color, &mut depth, &from_color, &from_depth);
        assert!(depth.iter().all(|&d| d == -1.0));
    }
}
