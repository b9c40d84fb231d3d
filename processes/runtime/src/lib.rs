//! The iceoryx2 stage runtime (in progress).
