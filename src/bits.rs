//! Keys of the output caches: numbers compared bit for bit (−0 is not 0; a NaN matches
//! the same NaN), so that a cached value is served only for exactly the same arguments.

/// The bits of the first N of `numbers`, in order: a cache key.
#[inline(always)]
pub(crate) fn key<'a, const N: usize>(numbers: impl Iterator<Item = &'a f64>) -> [u64; N] {
    let mut k = [0; N];
    for (slot, x) in k.iter_mut().zip(numbers) {
        *slot = x.to_bits();
    }
    k
}

/// Whether two keys hold the same bits. Branch-free and inlined: the caches are read
/// once per output on every exchange, where a call to `memcmp` showed in the profile.
#[inline(always)]
pub(crate) fn same<const N: usize>(a: &[u64; N], b: &[u64; N]) -> bool {
    let mut differ = 0;
    for i in 0..N {
        differ |= a[i] ^ b[i];
    }
    differ == 0
}

#[cfg(test)]
mod tests {
    use super::same;

    #[test]
    fn keys_match_only_bit_for_bit() {
        let key = |xs: [f64; 3]| xs.map(f64::to_bits);
        assert!(same(&key([1.0, -2.0, f64::NAN]), &key([1.0, -2.0, f64::NAN])));
        assert!(!same(&key([0.0, 1.0, 2.0]), &key([-0.0, 1.0, 2.0])));
        assert!(!same(&key([0.0, 1.0, 2.0]), &key([0.0, 1.0, 2.0 + f64::EPSILON * 2.0])));
    }
}
