//! A monotone priority queue (radix heap) over `u32` keys, for the fast-marching front.
//!
//! Fast marching only ever inserts keys no smaller than the last one taken out, and non-negative `f32`
//! times order like their bit patterns, so a radix heap fits: an entry sits in the bucket of the highest bit
//! where its key differs from the last key taken, and a pop redistributes one bucket at a time. Pushes are
//! O(1) and pops amortised O(log key range), with a few sequential vectors instead of a binary heap's
//! scattered sift paths. Ties come out in a fixed order (the last pushed first), so runs are reproducible.

/// Entries `(key, value)`; keys taken out never decrease.
pub(crate) struct RadixHeap {
    last: u32,
    buckets: [Vec<(u32, u32)>; 33],
}

impl RadixHeap {
    pub(crate) fn new() -> Self {
        Self { last: 0, buckets: std::array::from_fn(|_| Vec::new()) }
    }

    fn bucket(&self, key: u32) -> usize {
        (32 - (key ^ self.last).leading_zeros()) as usize
    }

    /// Inserts `value` under `key`, which must not be below the last key taken out.
    pub(crate) fn push(&mut self, key: u32, value: u32) {
        debug_assert!(key >= self.last, "radix heap keys must not decrease");
        let b = self.bucket(key);
        self.buckets[b].push((key, value));
    }

    /// Takes out an entry with the smallest key.
    pub(crate) fn pop(&mut self) -> Option<(u32, u32)> {
        if self.buckets[0].is_empty() {
            let b = self.buckets.iter().position(|v| !v.is_empty())?;
            let moved = std::mem::take(&mut self.buckets[b]);
            self.last = moved.iter().map(|&(k, _)| k).min().expect("the bucket is not empty");
            for &(k, v) in &moved {
                let to = self.bucket(k);
                self.buckets[to].push((k, v));
            }
            // Hand the (now empty) allocation back to its bucket for reuse.
            let mut moved = moved;
            moved.clear();
            if self.buckets[b].is_empty() {
                self.buckets[b] = moved;
            }
        }
        self.buckets[0].pop()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_key_order_under_monotone_use() {
        let mut heap = RadixHeap::new();
        let mut out = Vec::new();
        for (k, v) in [(5, 0), (3, 1), (900, 2), (3, 3), (70_000, 4)] {
            heap.push(k, v);
        }
        out.push(heap.pop().unwrap());
        heap.push(4, 5);
        heap.push(3, 6);
        while let Some(e) = heap.pop() {
            out.push(e);
        }
        let keys: Vec<u32> = out.iter().map(|e| e.0).collect();
        assert_eq!(keys, [3, 3, 3, 4, 5, 900, 70_000]);
        let mut values: Vec<u32> = out.iter().map(|e| e.1).collect();
        values.sort_unstable();
        assert_eq!(values, [0, 1, 2, 3, 4, 5, 6]);
        assert!(heap.pop().is_none());
    }
}
