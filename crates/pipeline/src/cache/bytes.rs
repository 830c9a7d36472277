//! Little-endian byte writing and bounds-checked reading for cache entries: every length is checked
//! against the bytes that remain before anything is allocated, so hostile input fails instead of panicking
//! or asking for memory its size does not justify.

use super::EntryError;

/// Appends little-endian values to a buffer.
#[derive(Default)]
pub(crate) struct Writer {
    bytes: Vec<u8>,
}

impl Writer {
    pub(crate) fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.bytes.extend_from_slice(b);
    }

    pub(crate) fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }

    pub(crate) fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    pub(crate) fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }

    pub(crate) fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }

    pub(crate) fn f64s(&mut self, v: &[f64]) {
        v.iter().for_each(|&x| self.f64(x));
    }

    /// A count, then one item each.
    pub(crate) fn list<T>(&mut self, items: &[T], mut item: impl FnMut(&mut Self, &T)) {
        self.usize(items.len());
        items.iter().for_each(|t| item(self, t));
    }

    /// A section: its length in bytes, then what `body` writes.
    pub(crate) fn section(&mut self, body: impl FnOnce(&mut Self)) {
        let mut inner = Writer::default();
        body(&mut inner);
        self.usize(inner.bytes.len());
        self.bytes(&inner.bytes);
    }
}

/// Reads little-endian values from a slice, failing with the name of what was being read.
pub(crate) struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes }
    }

    pub(crate) fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], EntryError> {
        if n > self.rest.len() {
            return Err(EntryError::Truncated { what, needed: n as u64, left: self.rest.len() as u64 });
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], EntryError> {
        Ok(self.take(N, what)?.try_into().expect("take returns exactly N bytes"))
    }

    pub(crate) fn u8(&mut self, what: &'static str) -> Result<u8, EntryError> {
        Ok(self.array::<1>(what)?[0])
    }

    pub(crate) fn u32(&mut self, what: &'static str) -> Result<u32, EntryError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn u64(&mut self, what: &'static str) -> Result<u64, EntryError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn usize(&mut self, what: &'static str) -> Result<usize, EntryError> {
        let v = self.u64(what)?;
        usize::try_from(v)
            .map_err(|_| EntryError::Invalid { what, problem: format!("{v} does not fit in memory") })
    }

    pub(crate) fn f32(&mut self, what: &'static str) -> Result<f32, EntryError> {
        Ok(f32::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn f64(&mut self, what: &'static str) -> Result<f64, EntryError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn f64s<const N: usize>(&mut self, what: &'static str) -> Result<[f64; N], EntryError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(what)?;
        }
        Ok(out)
    }

    /// A count, then that many items of at least `min_item_bytes` each: the count is checked against the
    /// bytes left before the list is allocated.
    pub(crate) fn list<T>(
        &mut self,
        min_item_bytes: usize,
        what: &'static str,
        item: impl FnMut(&mut Self) -> Result<T, EntryError>,
    ) -> Result<Vec<T>, EntryError> {
        self.list_at_most(u64::MAX, min_item_bytes, what, item)
    }

    /// [`Reader::list`] of at most `limit` items: a longer count is [`EntryError::OverLimit`] before
    /// anything is allocated or decoded, however many bytes follow.
    pub(crate) fn list_at_most<T>(
        &mut self,
        limit: u64,
        min_item_bytes: usize,
        what: &'static str,
        mut item: impl FnMut(&mut Self) -> Result<T, EntryError>,
    ) -> Result<Vec<T>, EntryError> {
        let count = self.u64(what)?;
        if count > limit {
            return Err(EntryError::OverLimit { what, count, limit });
        }
        let needed = count.saturating_mul(min_item_bytes.max(1) as u64);
        if needed > self.rest.len() as u64 {
            return Err(EntryError::Truncated { what, needed, left: self.rest.len() as u64 });
        }
        let mut out = Vec::with_capacity(count as usize);
        for _ in 0..count {
            out.push(item(self)?);
        }
        Ok(out)
    }

    /// A section written by [`Writer::section`], as a reader of its own.
    pub(crate) fn section(&mut self, what: &'static str) -> Result<Reader<'a>, EntryError> {
        let len = self.u64(what)?;
        let len = usize::try_from(len).unwrap_or(usize::MAX);
        Ok(Reader::new(self.take(len, what)?))
    }

    /// Fails if anything is left: a section holds exactly what its reader expects.
    pub(crate) fn finish(self, what: &'static str) -> Result<(), EntryError> {
        match self.rest.len() {
            0 => Ok(()),
            extra => Err(EntryError::TrailingBytes { what, extra: extra as u64 }),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_overlong_counts_fail_before_allocating() {
        let mut w = Writer::default();
        w.section(|w| {
            w.u32(7);
            w.f64(-0.5);
            w.list(&[1.5f32, 2.5], |w, v| w.f32(*v));
        });
        let bytes = w.into_bytes();
        let mut r = Reader::new(&bytes);
        let mut s = r.section("s").unwrap();
        assert_eq!(s.u32("a").unwrap(), 7);
        assert_eq!(s.f64("b").unwrap(), -0.5);
        assert_eq!(s.list(4, "c", |r| r.f32("c")).unwrap(), vec![1.5, 2.5]);
        s.finish("s").unwrap();
        r.finish("all").unwrap();

        let mut huge = Writer::default();
        huge.u64(u64::MAX);
        let bytes = huge.into_bytes();
        let err = Reader::new(&bytes).list(4, "items", |r| r.f32("item")).unwrap_err();
        assert!(matches!(err, EntryError::Truncated { what: "items", .. }), "{err}");
        assert!(Reader::new(&bytes).section("s").is_err());
    }

    #[test]
    fn a_list_over_its_limit_is_refused_even_when_the_bytes_are_there() {
        let mut w = Writer::default();
        w.list(&[1u32, 2, 3], |w, v| w.u32(*v));
        let bytes = w.into_bytes();
        let err = Reader::new(&bytes).list_at_most(2, 4, "items", |r| r.u32("item")).unwrap_err();
        assert_eq!(err, EntryError::OverLimit { what: "items", count: 3, limit: 2 });
        assert_eq!(Reader::new(&bytes).list_at_most(3, 4, "items", |r| r.u32("item")).unwrap(), [1, 2, 3]);
    }
}
