//! The private channel between the daemon (the tree's owner) and its gateway child: one end of
//! a `socketpair(AF_UNIX, SOCK_SEQPACKET)`, so messages keep their boundaries, arrive in order,
//! and the end of either process is seen by the other as the end of the stream (EOF).
//!
//! Nothing but the two processes can reach it (no name in any file system), and each side
//! treats what it reads as bytes to check ([`super::message`]).

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

/// The largest message either side sends (the socket buffers are sized for a few of them).
pub const MAX_MESSAGE: usize = 1 << 20;

/// What [`Channel::recv`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Received {
    /// A message of this many bytes is in the buffer.
    Message(usize),
    /// Nothing to read now.
    Empty,
    /// The other side is gone (EOF, or the socket failed).
    Closed,
}

/// One end of the channel.
#[derive(Debug)]
pub struct Channel {
    fd: OwnedFd,
}

/// What [`Channel::wait`] saw.
#[derive(Clone, Copy, Debug, Default)]
pub struct Ready {
    /// The channel has a message (or was closed).
    pub readable: bool,
    /// The channel has room for a message.
    pub writable: bool,
    /// Which of the other file descriptors waited on are readable.
    pub others: [bool; 2],
}

impl Channel {
    /// A connected pair: the owner's end (close-on-exec) and the child's, whose descriptor is
    /// to be inherited across `exec` (see [`Channel::inheritable`]).
    ///
    /// # Errors
    /// When the sockets cannot be made.
    pub fn pair() -> io::Result<(Channel, Channel)> {
        let mut fds = [0; 2];
        // SAFETY: `fds` has room for the two descriptors socketpair writes.
        let rc = unsafe {
            libc::socketpair(libc::AF_UNIX, libc::SOCK_SEQPACKET | libc::SOCK_CLOEXEC, 0, fds.as_mut_ptr())
        };
        if rc != 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: both descriptors were just made and are owned by nobody else.
        let (a, b) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
        let (a, b) = (Channel { fd: a }, Channel { fd: b });
        for end in [&a, &b] {
            end.size_buffers();
        }
        Ok((a, b))
    }

    /// The channel on a descriptor this process inherited.
    ///
    /// # Safety
    /// `fd` must be an open `SOCK_SEQPACKET` socket that nothing else in the process owns.
    pub unsafe fn from_raw(fd: RawFd) -> Channel {
        // SAFETY: the caller's promise.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: fcntl on an open descriptor.
        unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_SETFD, libc::FD_CLOEXEC) };
        Channel { fd }
    }

    /// The descriptor, to pass to a child (its close-on-exec flag is cleared between fork and
    /// exec by [`Channel::inherit_in_child`]).
    pub fn inheritable(&self) -> RawFd {
        self.fd.as_raw_fd()
    }

    /// Clears close-on-exec of `fd`; called between fork and exec (async-signal-safe).
    pub fn inherit_in_child(fd: RawFd) -> io::Result<()> {
        // SAFETY: fcntl is async-signal-safe; `fd` is open in the forked process.
        if unsafe { libc::fcntl(fd, libc::F_SETFD, 0) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }

    fn size_buffers(&self) {
        let size: libc::c_int = 4 * MAX_MESSAGE as libc::c_int;
        for option in [libc::SO_SNDBUF, libc::SO_RCVBUF] {
            // SAFETY: a valid socket and a c_int option value. The kernel caps it at
            // wmem_max/rmem_max; a smaller buffer only means fewer messages in flight.
            unsafe {
                libc::setsockopt(
                    self.fd.as_raw_fd(),
                    libc::SOL_SOCKET,
                    option,
                    (&raw const size).cast(),
                    size_of::<libc::c_int>() as libc::socklen_t,
                )
            };
        }
    }

    /// Sends one message made of `parts` (gathered, not copied). With `block` false, `Ok(false)`
    /// when the socket has no room now.
    ///
    /// # Errors
    /// When the other side is gone or the message is too large.
    pub fn send(&self, parts: &[&[u8]], block: bool) -> io::Result<bool> {
        let mut iov: smallvec::SmallVec<[libc::iovec; 4]> = parts
            .iter()
            .map(|p| libc::iovec { iov_base: p.as_ptr() as *mut libc::c_void, iov_len: p.len() })
            .collect();
        // SAFETY: a zeroed msghdr is valid; it then points at `iov`, which outlives the call.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = iov.as_mut_ptr();
        msg.msg_iovlen = iov.len() as _;
        let flags = libc::MSG_NOSIGNAL | if block { 0 } else { libc::MSG_DONTWAIT };
        loop {
            // SAFETY: `msg` describes readable buffers for the whole call.
            let n = unsafe { libc::sendmsg(self.fd.as_raw_fd(), &raw const msg, flags) };
            if n >= 0 {
                return Ok(true);
            }
            let e = io::Error::last_os_error();
            match e.kind() {
                io::ErrorKind::Interrupted => {}
                io::ErrorKind::WouldBlock => return Ok(false),
                _ => return Err(e),
            }
        }
    }

    /// Reads one message into `buf` (sized to [`MAX_MESSAGE`]) without waiting. A message
    /// longer than that is cut, and reported as one of `MAX_MESSAGE + 1` bytes, which no
    /// decoder accepts.
    pub fn recv(&self, buf: &mut Vec<u8>) -> Received {
        buf.resize(MAX_MESSAGE, 0);
        loop {
            // SAFETY: `buf` has MAX_MESSAGE writable bytes.
            let n = unsafe {
                libc::recv(
                    self.fd.as_raw_fd(),
                    buf.as_mut_ptr().cast(),
                    MAX_MESSAGE,
                    libc::MSG_DONTWAIT | libc::MSG_TRUNC,
                )
            };
            if n > 0 {
                return Received::Message((n as usize).min(MAX_MESSAGE + 1));
            }
            if n == 0 {
                return Received::Closed;
            }
            match io::Error::last_os_error().kind() {
                io::ErrorKind::Interrupted => {}
                io::ErrorKind::WouldBlock => return Received::Empty,
                _ => return Received::Closed,
            }
        }
    }

    /// Blocks until the channel is readable (or writable, with `write`), one of `others` is
    /// readable, a signal arrives, or `timeout` passes.
    pub fn wait(&self, others: [Option<RawFd>; 2], write: bool, timeout: Duration) -> Ready {
        let events = libc::POLLIN | if write { libc::POLLOUT } else { 0 };
        let other =
            |fd: Option<RawFd>| libc::pollfd { fd: fd.unwrap_or(-1), events: libc::POLLIN, revents: 0 };
        let mut fds = [
            libc::pollfd { fd: self.fd.as_raw_fd(), events, revents: 0 },
            other(others[0]),
            other(others[1]),
        ];
        // Rounded up: a deadline less than a millisecond away is waited for, not spun to.
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
        // SAFETY: `fds` is a valid array of three pollfd (a negative fd is ignored by poll).
        let n = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
        if n <= 0 {
            return Ready::default();
        }
        let gone = libc::POLLHUP | libc::POLLERR;
        Ready {
            readable: fds[0].revents & (libc::POLLIN | gone) != 0,
            writable: fds[0].revents & libc::POLLOUT != 0,
            others: [fds[1].revents & libc::POLLIN != 0, fds[2].revents & libc::POLLIN != 0],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_keep_their_boundaries_and_the_end_is_seen() {
        let (a, b) = Channel::pair().unwrap();
        assert!(a.send(&[b"he", b"llo"], true).unwrap());
        assert!(a.send(&[b"!"], true).unwrap());
        let mut buf = Vec::new();
        assert_eq!(b.recv(&mut buf), Received::Message(5));
        assert_eq!(&buf[..5], b"hello");
        assert_eq!(b.recv(&mut buf), Received::Message(1));
        assert_eq!(b.recv(&mut buf), Received::Empty);
        assert!(b.wait([None; 2], true, Duration::from_millis(10)).writable);
        drop(a);
        assert!(b.wait([None; 2], false, Duration::from_secs(5)).readable);
        assert_eq!(b.recv(&mut buf), Received::Closed);
    }
}
