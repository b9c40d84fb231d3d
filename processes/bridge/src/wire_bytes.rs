//! The messages whose bytes may cross Zenoh as they are: [`WireBytes`], an `unsafe trait`
//! whose every implementation is guarded by compile-time layout checks ([`assert_plain_layout!`]):
//! the type's size is the sum of its fields' sizes (no padding: every byte is initialised) and
//! each field is a plain integer or float (every bit pattern is a valid value).

use qc_runtime::ports::TopicMsg;
use qc_stages::{Command, Estimate, Measurement, PlantSample};
use qc_wire::{CommandMsg, EstimateMsg, Header, MeasMsg, PlantMsg};

/// A wire message that can be sent as its bytes and rebuilt from any bytes of its length.
///
/// # Safety
/// The type is `#[repr(C)]`, has no padding byte (all its bytes are initialised, so reading
/// them is defined) and holds only integer and float fields (every bit pattern is a valid
/// value, so rebuilding it from received bytes is defined). Implement it only through
/// [`wire_bytes!`], which checks the header's and the body's layouts at compile time.
pub unsafe trait WireBytes: TopicMsg {}

/// A field type of which every bit pattern is a value, with no padding of its own.
///
/// # Safety
/// Implemented only for primitive integers and floats.
pub unsafe trait Plain {}
// SAFETY: primitive integers and floats: no padding, every bit pattern valid.
unsafe impl Plain for u32 {}
// SAFETY: as above.
unsafe impl Plain for u64 {}
// SAFETY: as above.
unsafe impl Plain for f64 {}

/// The size of the field that `get` selects; it accepts only [`Plain`] fields. Used by
/// [`assert_plain_layout!`] in const context (the selector is never called).
pub const fn plain_field_size<T, F: Plain>(_get: fn(&T) -> &F) -> usize {
    std::mem::size_of::<F>()
}

/// Compile-time proof that a `#[repr(C)]` struct is plain: its size is the sum of the sizes of
/// the fields listed (so there is no padding, and no field left unlisted), each of them
/// [`Plain`].
///
/// ```
/// #[repr(C)]
/// struct Packed { a: u64, b: u32, c: u32 }
/// qc_bridge::assert_plain_layout!(Packed { a, b, c });
/// ```
///
/// A struct with padding does not compile:
///
/// ```compile_fail
/// #[repr(C)]
/// struct Padded { a: u32, b: u64 }
/// qc_bridge::assert_plain_layout!(Padded { a, b });
/// ```
///
/// Nor does one with a field that is not a plain number:
///
/// ```compile_fail
/// #[repr(C)]
/// struct Flag { a: u64, b: bool }
/// qc_bridge::assert_plain_layout!(Flag { a, b });
/// ```
#[macro_export]
macro_rules! assert_plain_layout {
    ($ty:ty { $($field:ident),+ $(,)? }) => {
        const _: () = assert!(
            0 $(+ $crate::wire_bytes::plain_field_size(|v: &$ty| &v.$field))+
                == ::std::mem::size_of::<$ty>(),
            concat!(stringify!($ty), " has padding or a field not listed")
        );
    };
}

/// `unsafe impl WireBytes` for a topic message `{ hdr: Header, body: $body }` after checking at
/// compile time that the message is the header then the body with no padding, and that both
/// are plain.
macro_rules! wire_bytes {
    ($msg:ty, $body:ty { $($field:ident),+ $(,)? }) => {
        assert_plain_layout!($body { $($field),+ });
        const _: () = assert!(
            std::mem::size_of::<$msg>()
                == std::mem::size_of::<Header>() + std::mem::size_of::<$body>()
                && std::mem::offset_of!($msg, body) == std::mem::size_of::<Header>()
                && std::mem::align_of::<$msg>() == std::mem::align_of::<u64>(),
            concat!(stringify!($msg), " is not its header then its body")
        );
        // SAFETY: the asserts above: the message is the plain header then the plain body, no
        // padding anywhere, every field an integer or a float.
        unsafe impl WireBytes for $msg {}
    };
}

assert_plain_layout!(Header {
    tick,
    publish_ns,
    input_recv_ns,
    cmd_recv_ns,
    flags,
    _pad
});

wire_bytes!(
    PlantMsg,
    PlantSample {
        x1,
        x2,
        x3,
        x4,
        zr,
        w,
        acc_u,
        acc_s,
        fa_applied
    }
);
wire_bytes!(
    MeasMsg,
    Measurement {
        acc_u,
        acc_s,
        fa_applied
    }
);
wire_bytes!(
    EstimateMsg,
    Estimate {
        x1,
        x2,
        x3,
        x4,
        ds0,
        p55,
        window_std,
        active,
        stop
    }
);
wire_bytes!(
    CommandMsg,
    Command {
        fa,
        fa_raw,
        u,
        s,
        ex_abs,
        active,
        saturated
    }
);
