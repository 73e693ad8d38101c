//! Connected components (8-connected) of thresholded runs, with the
//! statistics the detector needs: pixel count, bounding box, centroid.

use crate::filter::Run;

/// One connected object of a binary image.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    pub pixels: u32,
    /// Inclusive pixel bounds.
    pub x_min: u32,
    pub y_min: u32,
    pub x_max: u32,
    pub y_max: u32,
    /// Mean pixel position (pixel centres at integers).
    pub centroid_px: [f64; 2],
    /// Indices into the run list the components were built from.
    pub runs: Vec<u32>,
}

impl Component {
    pub fn width(&self) -> u32 {
        self.x_max - self.x_min + 1
    }

    pub fn height(&self) -> u32 {
        self.y_max - self.y_min + 1
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Groups runs (sorted by row, then x, as the threshold emits them) into
/// 8-connected components.
pub fn label_runs(runs: &[Run]) -> Vec<Component> {
    let n = runs.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    // Runs of the previous row: [prev_start, prev_end); of this row: [row_start, i).
    let (mut prev_start, mut prev_end, mut row_start) = (0usize, 0usize, 0usize);
    for i in 0..n {
        if i > 0 && runs[i].y != runs[i - 1].y {
            let adjacent = runs[i].y == runs[i - 1].y + 1;
            prev_start = row_start;
            prev_end = i;
            row_start = i;
            if !adjacent {
                prev_start = i;
                prev_end = i;
            }
        }
        let r = runs[i];
        // Skip previous-row runs that end left of this one's reach.
        while prev_start < prev_end && runs[prev_start].x1 < r.x0 {
            prev_start += 1;
        }
        let mut j = prev_start;
        while j < prev_end && runs[j].x0 <= r.x1 {
            let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j as u32));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
            j += 1;
        }
    }
    let mut index_of_root = vec![u32::MAX; n];
    let mut out: Vec<Component> = Vec::new();
    let mut sums: Vec<[f64; 2]> = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        let root = find(&mut parent, i as u32) as usize;
        if index_of_root[root] == u32::MAX {
            index_of_root[root] = out.len() as u32;
            out.push(Component {
                pixels: 0,
                x_min: u32::MAX,
                y_min: u32::MAX,
                x_max: 0,
                y_max: 0,
                centroid_px: [0.0; 2],
                runs: Vec::new(),
            });
            sums.push([0.0; 2]);
        }
        let k = index_of_root[root] as usize;
        let c = &mut out[k];
        let len = r.x1 - r.x0;
        c.pixels += len;
        c.x_min = c.x_min.min(r.x0);
        c.x_max = c.x_max.max(r.x1 - 1);
        c.y_min = c.y_min.min(r.y);
        c.y_max = c.y_max.max(r.y);
        c.runs.push(i as u32);
        // Σx over the run = len·(x0 + x1 − 1)/2.
        sums[k][0] += f64::from(len) * (f64::from(r.x0) + f64::from(r.x1 - 1)) / 2.0;
        sums[k][1] += f64::from(len) * f64::from(r.y);
    }
    for (c, s) in out.iter_mut().zip(&sums) {
        let n = f64::from(c.pixels);
        c.centroid_px = [s[0] / n, s[1] / n];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs_of(mask: &[&str]) -> Vec<Run> {
        let mut runs = Vec::new();
        for (y, row) in mask.iter().enumerate() {
            let b = row.as_bytes();
            let mut x = 0;
            while x < b.len() {
                if b[x] == b'#' {
                    let s = x;
                    while x < b.len() && b[x] == b'#' {
                        x += 1;
                    }
                    runs.push(Run { y: y as u32, x0: s as u32, x1: x as u32 });
                } else {
                    x += 1;
                }
            }
        }
        runs
    }

    #[test]
    fn eight_connected_objects_and_their_stats() {
        let runs = runs_of(&["##....#", "..#...#", "...#...", "......#", "", "###.###"]);
        let comps = label_runs(&runs);
        let sizes: Vec<u32> = comps.iter().map(|c| c.pixels).collect();
        // Diagonal chain (4 px), right column (2 px), lone pixel, bottom bars.
        assert_eq!(sizes, vec![4, 2, 1, 3, 3]);
        let chain = &comps[0];
        assert_eq!((chain.x_min, chain.y_min, chain.x_max, chain.y_max), (0, 0, 3, 2));
        assert!((chain.centroid_px[0] - 1.5).abs() < 1e-12);
        assert!((chain.centroid_px[1] - 0.75).abs() < 1e-12);
    }

    #[test]
    fn u_shapes_merge() {
        let runs = runs_of(&["#...#", "#...#", "#####"]);
        assert_eq!(label_runs(&runs).len(), 1);
        let runs = runs_of(&["#.#.#", ".#.#."]);
        assert_eq!(label_runs(&runs).len(), 1);
    }
}
