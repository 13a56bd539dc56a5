//! The bytes of an FMU plant's discrete state in a checkpoint (docs/checkpoints.md): the
//! FMU's own serialised FMU state, and what cosync keeps beside the instance between steps,
//! which the FMU state does not hold — its next time event (read from the last event
//! update), the event indicators at the current step's start, the nominals and the time
//! last set. All of it, so that a resumed run's first attempt is the uninterrupted run's.
//!
//! Layout (little-endian): `COSYNCFS`, version u32 (1), `t` as f64 bits, the next event
//! (u8 0/1, then f64 bits), the indicators and the nominals (each u8 0/1, then u32 count and
//! f64 bits), the FMU state (u64 length, bytes). Nothing follows.

const MAGIC: &[u8; 8] = b"COSYNCFS";
const VERSION: u32 = 1;

/// An FMU plant's discrete state.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Saved {
    pub t: f64,
    pub next_event: Option<f64>,
    pub z_start: Option<Vec<f64>>,
    pub nominals: Option<Vec<f64>>,
    /// `fmi2SerializeFMUstate`'s bytes (FMI 3.0: `fmi3SerializeFMUState`'s).
    pub fmu: Vec<u8>,
}

impl Saved {
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + self.fmu.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&self.t.to_bits().to_le_bytes());
        match self.next_event {
            Some(t) => {
                out.push(1);
                out.extend_from_slice(&t.to_bits().to_le_bytes());
            }
            None => out.push(0),
        }
        for v in [&self.z_start, &self.nominals] {
            match v {
                Some(v) => {
                    out.push(1);
                    // Lengths are an FMU's state count or indicator count: far below u32.
                    out.extend_from_slice(
                        &u32::try_from(v.len()).unwrap_or(u32::MAX).to_le_bytes(),
                    );
                    for x in v {
                        out.extend_from_slice(&x.to_bits().to_le_bytes());
                    }
                }
                None => out.push(0),
            }
        }
        out.extend_from_slice(&(self.fmu.len() as u64).to_le_bytes());
        out.extend_from_slice(&self.fmu);
        out
    }

    /// The state in `bytes`, or what is wrong with them.
    pub fn decode(bytes: &[u8]) -> Result<Self, &'static str> {
        let mut r = Reader(bytes);
        if r.take(8)? != MAGIC {
            return Err("it does not start with COSYNCFS");
        }
        if r.u32()? != VERSION {
            return Err("another format version");
        }
        let t = r.f64()?;
        let next_event = if r.flag()? { Some(r.f64()?) } else { None };
        let mut vectors = [None, None];
        for v in &mut vectors {
            if r.flag()? {
                let n = r.u32()? as usize;
                if n > r.0.len() / 8 {
                    return Err("it is truncated");
                }
                *v = Some((0..n).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?);
            }
        }
        let [z_start, nominals] = vectors;
        let n = usize::try_from(r.u64()?).map_err(|_| "it is truncated")?;
        let fmu = r.take(n)?.to_vec();
        if !r.0.is_empty() {
            return Err("bytes follow its end");
        }
        Ok(Self {
            t,
            next_event,
            z_start,
            nominals,
            fmu,
        })
    }
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], &'static str> {
        if self.0.len() < n {
            return Err("it is truncated");
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u32(&mut self) -> Result<u32, &'static str> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64, &'static str> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, &'static str> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn flag(&mut self) -> Result<bool, &'static str> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err("a flag is neither 0 nor 1"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_state_decodes_to_itself_and_damage_is_refused() {
        let s = Saved {
            t: 1.25,
            next_event: Some(2.7),
            z_start: Some(vec![-0.5]),
            nominals: None,
            fmu: vec![1, 2, 3, 4, 5],
        };
        let bytes = s.encode();
        assert_eq!(Saved::decode(&bytes), Ok(s));
        assert_eq!(
            Saved::decode(&bytes[..bytes.len() - 1]),
            Err("it is truncated")
        );
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(Saved::decode(&longer), Err("bytes follow its end"));
        let mut other = bytes;
        other[0] = b'X';
        assert!(Saved::decode(&other).is_err());
    }
}
