"""The package's PEP 517 build backend: maturin's, as it is, with one setting.

Without cargo on PATH, maturin's backend would download a Rust toolchain into a temporary
folder (puccinialin) and build with it: minutes on every install, and an obscure network error
where the machine cannot reach the toolchain's servers. With MATURIN_NO_INSTALL_RUST set it
stops instead, with maturin's own message: "Cargo, the Rust package manager, is not installed
or is not on PATH ... Install it through the system's package manager or via
https://rustup.rs/". The native reader is the bench's own log crate: build it with the Rust
toolchain that builds the bench.
"""

import os

os.environ.setdefault("MATURIN_NO_INSTALL_RUST", "1")

# Every hook of maturin's backend.
from maturin import (  # noqa: E402,F401
    build_editable,
    build_sdist,
    build_wheel,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_wheel,
)
