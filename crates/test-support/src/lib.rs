//! Test aids shared by the workspace's test suites. Only ever a dev-dependency: nothing here is
//! part of a shipped API.
//!
//! - [`alloc`]: the counting global allocator of the allocation tests ("the 1 kHz loop allocates
//!   nothing", "a 300 s recording stays in bounded memory").
//! - [`kinematics`]: configurations inside a robot's limits, a URDF without collisions for `k`.
//! - [`scripted::ScriptedGrasp`]: the open-loop grasp baseline (an oracle policy that knows the
//!   gap) of the simulation's tests, benchmarks and examples.
//! - [`real_data`]: the real arms' logs (`TG_REAL_DATA`, else the first `shared/data/real` in an
//!   ancestor of the repository root), missing = a failure under `CI=true`, a loud skip otherwise.
//! - [`scenes::edge_of_reach_set`]: a set with a scene whose `far` start cannot be reached.
//! - [`synthetic`]: free-motion data with a known bias, for the calibration's tests and benches.
//! - [`training`]: for the same, a training run never cancelled, an optimiser step's fixed batch
//!   and the load-robust minimum time of a call.
//! - [`in_child_under_address_limit`]: the hostile-input suites run their corpus a second time
//!   in a child process whose address space is capped, so that an allocation of a size taken on
//!   trust (a claimed terabyte, a read of `/dev/zero`) aborts the child instead of passing after
//!   filling memory.
#![warn(unreachable_pub)]

pub mod alloc;
pub mod kinematics;
pub mod real_data;
pub mod scenes;
pub mod scripted;
pub mod synthetic;
pub mod training;

/// The cap the hostile-input suites run under: far above what any case legitimately needs.
pub const HOSTILE_ADDRESS_SPACE_BYTES: u64 = 1 << 30;

/// The environment variable that tells a re-run test binary which test is its child run.
const CHILD_ENV: &str = "TG_TEST_SUPPORT_CHILD";

/// Caps this process's address space (`RLIMIT_AS`) at `bytes`. Only a system call, so it may
/// run in a `pre_exec` hook between fork and exec.
///
/// # Errors
/// The operating system's, if the limit cannot be set.
#[cfg(unix)]
pub fn set_address_space_limit(bytes: u64) -> std::io::Result<()> {
    let limit = libc::rlimit {
        rlim_cur: bytes as libc::rlim_t,
        rlim_max: bytes as libc::rlim_t,
    };
    // SAFETY: a valid struct; it only lowers this process's own limit.
    if unsafe { libc::setrlimit(libc::RLIMIT_AS, &limit) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Runs `body` in a child process capped at `bytes` of address space: this test binary run
/// again with only the test `test_name` (which must be the calling test's exact name). In the
/// child, the cap is set and checked to bite before `body` runs; in the parent, the child's
/// success is asserted, with its output on failure.
///
/// # Panics
/// In the parent, when the child fails; in the child, when the cap cannot be set or does not
/// bite, or when `body` panics.
#[cfg(unix)]
pub fn in_child_under_address_limit(test_name: &str, bytes: u64, body: impl FnOnce()) {
    if std::env::var(CHILD_ENV).is_ok_and(|name| name == test_name) {
        set_address_space_limit(bytes).expect("setrlimit(RLIMIT_AS)");
        // The limit must bite, or the test proves nothing. The probe escapes through
        // `black_box`: an allocation nothing uses may be elided by the optimiser (it was, in
        // release builds), and then the reservation "succeeds" under any limit.
        let mut probe: Vec<u8> = Vec::new();
        let reserved = probe.try_reserve(2 * bytes as usize);
        std::hint::black_box(&mut probe);
        assert!(reserved.is_err(), "RLIMIT_AS not in force");
        body();
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().expect("the test binary"))
        .args(["--exact", test_name, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, test_name)
        .output()
        .expect("re-running the test binary");
    assert!(
        out.status.success(),
        "child under RLIMIT_AS failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
