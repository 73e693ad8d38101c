//! SocketCAN I/O (Linux): our [`CanFrame`]s on a classic or FD raw socket.

use crate::framing::can::{CanFrame, CanMode};
use socketcan::{CanAnyFrame, EmbeddedFrame, ExtendedId, Frame};

/// A raw CAN socket bound to one interface.
#[derive(Debug)]
pub enum Socket {
    Classic(socketcan::tokio::CanSocket),
    Fd(socketcan::tokio::CanFdSocket),
}

fn invalid(what: &str) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, what.to_owned())
}

impl Socket {
    pub fn open(iface: &str, mode: CanMode) -> std::io::Result<Self> {
        let explain = |e: std::io::Error| {
            if e.raw_os_error() == Some(97) {
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "this kernel has no CAN support (socket(AF_CAN): {e}); load the can, can-raw and vcan modules, or use slcan:"
                    ),
                )
            } else {
                std::io::Error::new(e.kind(), format!("cannot open CAN interface {iface}: {e}"))
            }
        };
        Ok(match mode {
            CanMode::Classic => Socket::Classic(socketcan::tokio::CanSocket::open(iface).map_err(explain)?),
            CanMode::Fd => Socket::Fd(socketcan::tokio::CanFdSocket::open(iface).map_err(explain)?),
        })
    }

    pub async fn write(&self, f: &CanFrame) -> std::io::Result<()> {
        let id = ExtendedId::new(f.id & 0x1fff_ffff).ok_or_else(|| invalid("CAN id out of range"))?;
        match self {
            Socket::Classic(s) => {
                let frame =
                    socketcan::CanFrame::new(id, f.bytes()).ok_or_else(|| invalid("classic CAN frame over 8 bytes"))?;
                s.write_frame(frame).await
            }
            Socket::Fd(s) => {
                if f.len <= 8 {
                    let frame = socketcan::CanDataFrame::new(id, f.bytes()).ok_or_else(|| invalid("bad CAN frame"))?;
                    s.write_frame(&frame).await
                } else {
                    let frame = socketcan::CanFdFrame::new(id, f.bytes()).ok_or_else(|| invalid("bad CAN FD frame"))?;
                    s.write_frame(&frame).await
                }
            }
        }
    }

    /// The next extended-id data frame; `Ok(None)` for frames that are not ours.
    pub async fn read(&self) -> std::io::Result<Option<CanFrame>> {
        let ours = |extended: bool, id: u32, data: &[u8]| extended.then(|| CanFrame::new(id, data));
        match self {
            Socket::Classic(s) => match s.read_frame().await? {
                socketcan::CanFrame::Data(d) => Ok(ours(d.is_extended(), d.raw_id(), d.data())),
                _ => Ok(None),
            },
            Socket::Fd(s) => match s.read_frame().await? {
                CanAnyFrame::Normal(d) => Ok(ours(d.is_extended(), d.raw_id(), d.data())),
                CanAnyFrame::Fd(d) => Ok(ours(d.is_extended(), d.raw_id(), d.data())),
                _ => Ok(None),
            },
        }
    }
}
