//! Whole RTDE packets out of a TCP byte stream.

use super::{HEADER, ProtoError};

/// Whole packets out of a TCP byte stream: bytes go in as they arrive ([`push`](Self::push)),
/// packets come out when complete ([`next_packet`](Self::next_packet)); a packet split across
/// reads or several in one read both work. A header size below 3 or above the limit loses
/// the framing: the stream is unusable after that error.
#[derive(Debug)]
pub struct StreamDecoder {
    buf: Vec<u8>,
    start: usize,
    max: usize,
}

impl StreamDecoder {
    /// A decoder that refuses packets larger than `max` bytes.
    pub fn new(max: usize) -> StreamDecoder {
        StreamDecoder {
            buf: Vec::with_capacity(max.min(1 << 16)),
            start: 0,
            max,
        }
    }

    /// Appends bytes read from the stream.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes received and not yet returned as packets.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// The next whole packet (header included), `None` until one is complete.
    pub fn next_packet(&mut self) -> Result<Option<&[u8]>, ProtoError> {
        let rest = &self.buf[self.start..];
        if rest.len() < HEADER {
            return Ok(None);
        }
        let size = usize::from(u16::from_be_bytes([rest[0], rest[1]]));
        if size < HEADER {
            return Err(ProtoError::TooSmall(size));
        }
        if size > self.max {
            return Err(ProtoError::TooLarge {
                size,
                max: self.max,
            });
        }
        if rest.len() < size {
            return Ok(None);
        }
        let from = self.start;
        self.start += size;
        Ok(Some(&self.buf[from..from + size]))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::super::ClientPacket;
    use super::*;

    fn client(p: ClientPacket) -> Vec<u8> {
        let mut out = Vec::new();
        p.encode(&mut out).unwrap();
        out
    }

    #[test]
    fn the_stream_decoder_handles_split_and_coalesced_packets() {
        let mut stream = Vec::new();
        stream.extend(client(ClientPacket::Start));
        stream.extend(client(ClientPacket::SetupInputs {
            names: vec!["input_int_register_24".into()],
        }));
        stream.extend(client(ClientPacket::DataPackage(vec![1; 100])));
        // One byte at a time, then everything at once: the same packets.
        for chunk in [1, stream.len()] {
            let mut d = StreamDecoder::new(4096);
            let mut got = Vec::new();
            for part in stream.chunks(chunk) {
                d.push(part);
                while let Some(p) = d.next_packet().unwrap() {
                    got.push(ClientPacket::decode(p).unwrap());
                }
            }
            assert_eq!(got.len(), 3, "chunk {chunk}");
            assert_eq!(got[0], ClientPacket::Start);
            assert_eq!(got[2], ClientPacket::DataPackage(vec![1; 100]));
            assert_eq!(d.pending(), 0);
        }
        let mut d = StreamDecoder::new(64);
        d.push(&[0x10, 0, b'U']);
        assert_eq!(
            d.next_packet(),
            Err(ProtoError::TooLarge {
                size: 4096,
                max: 64
            })
        );
        let mut d = StreamDecoder::new(64);
        d.push(&[0, 1, b'U']);
        assert_eq!(d.next_packet(), Err(ProtoError::TooSmall(1)));
    }
}
