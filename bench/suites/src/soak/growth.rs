//! What a soak's samples and timing say: each resource's trend after the warm-up against its
//! bound, the latency per bucket of ticks, and the memory a soak of N ticks keeps.

use qc_analysis::platform::PlatformSample;
use qc_analysis::timing::Percentiles;
use qc_log::TickTiming;
use qc_session::resources::ResourceSample;

/// A resource's trend after the warm-up.
#[derive(Debug, Clone, PartialEq)]
pub struct Growth {
    pub name: &'static str,
    pub unit: &'static str,
    pub first: f64,
    pub last: f64,
    pub max: f64,
    /// Least-squares slope, units per hour.
    pub slope_per_h: f64,
    /// The largest growth allowed (last - first).
    pub bound: f64,
    pub ok: bool,
}

/// A resource: (name, unit, accessor, bound on growth).
type Series = (&'static str, &'static str, fn(&ResourceSample) -> f64, f64);

/// [`growth`] with the samples' times measured from the ring's first release (when it has one):
/// the sampler starts before the stages do, and their start-up (longer on a busy machine) is
/// not part of the soak's warm-up.
pub fn growth_on_ring_clock(
    samples: &mut [ResourceSample],
    first_release_ns: Option<u64>,
    warmup_s: f64,
    end_s: f64,
    rss_bound_kib: f64,
) -> Vec<Growth> {
    if let Some(t0) = first_release_ns {
        samples.iter_mut().for_each(|s| s.rebase(t0));
    }
    growth(samples, warmup_s, end_s, rss_bound_kib)
}

/// The trend of each resource between the warm-up and the end of the ticks (samples at
/// `warmup_s <= t <= end_s`, at least the last two; the samples after `end_s` see the stages
/// exiting).
pub fn growth(
    samples: &[ResourceSample],
    warmup_s: f64,
    end_s: f64,
    rss_bound_kib: f64,
) -> Vec<Growth> {
    let mut after: Vec<&ResourceSample> = samples
        .iter()
        .filter(|s| s.t_s >= warmup_s && s.t_s <= end_s)
        .collect();
    if after.len() < 2 {
        after = samples.iter().rev().take(2).rev().collect();
    }
    let series: [Series; 6] = [
        (
            "resident memory",
            "KiB",
            |s| s.rss_kib as f64,
            rss_bound_kib,
        ),
        (
            "of which the bench process",
            "KiB",
            |s| s.bench_rss_kib as f64,
            rss_bound_kib,
        ),
        (
            "the bench's heap in use",
            "KiB",
            |s| s.bench_heap_kib as f64,
            rss_bound_kib,
        ),
        ("open file descriptors", "fds", |s| s.fds as f64, 0.0),
        (
            "/dev/shm and iceoryx2 root",
            "bytes",
            |s| s.shm_bytes as f64,
            0.0,
        ),
        ("processes", "processes", |s| s.processes as f64, 0.0),
    ];
    series
        .iter()
        .map(|&(name, unit, f, bound)| {
            let xs: Vec<f64> = after.iter().map(|s| s.t_s).collect();
            let ys: Vec<f64> = after.iter().map(|s| f(s)).collect();
            let n = xs.len() as f64;
            let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
            let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
            let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
            let slope = if sxx > 0.0 { sxy / sxx * 3600.0 } else { 0.0 };
            let first = ys.first().copied().unwrap_or(0.0);
            let last = ys.last().copied().unwrap_or(0.0);
            let max = ys.iter().copied().fold(f64::MIN, f64::max);
            Growth {
                name,
                unit,
                first,
                last,
                max,
                slope_per_h: slope,
                bound,
                // Nothing may end above its first value by more than the bound, and no
                // sample may rise above it by more than the bound either.
                ok: last - first <= bound && max - first <= bound.max(0.0) + rss_slack(unit),
            }
        })
        .collect()
}

/// Resident memory may wobble by a page or two between samples; the end point is what counts.
fn rss_slack(unit: &str) -> f64 {
    if unit == "KiB" {
        256.0
    } else {
        0.0
    }
}

/// The most memory the MCAP writer keeps per chunk until it writes the file's summary: MCAP puts
/// the chunk index at the end of the file, so the writer holds one `ChunkIndex` per chunk
/// (mcap 0.26: 104 bytes, in a vector that doubles, so at most 208), its map of channel offsets
/// (one B-tree leaf: 144 bytes with the allocator's overhead) and its compression name (32).
/// This is the one resource a soak's process may grow by, in proportion to the log's chunks.
pub const INDEX_BYTES_PER_CHUNK: f64 = 512.0;

/// The growth allowed for the memory rows: the fixed bound, plus the log's index for the chunks
/// written after the warm-up (the chunks are spread evenly over the run).
pub fn memory_bound_kib(rss_bound_kib: u64, chunks: u32, duration_s: f64, warmup_s: f64) -> f64 {
    let after = ((duration_s - warmup_s) / duration_s).clamp(0.0, 1.0);
    rss_bound_kib as f64 + chunks as f64 * after * INDEX_BYTES_PER_CHUNK / 1024.0
}

/// The bytes a soak keeps per tick until its end: the physics record and the timing (the
/// collector's buffers, allocated and touched before the first tick) and the platform sample.
pub fn bytes_per_tick() -> u64 {
    (std::mem::size_of::<qc_stages::TickRecord>()
        + std::mem::size_of::<TickTiming>()
        + std::mem::size_of::<PlatformSample>()) as u64
}

/// An error when `ticks` would hold more than 80 % of the `available` memory (bytes).
pub fn check_memory(ticks: u64, available: u64) -> Result<(), super::SoakError> {
    let need = ticks.saturating_mul(bytes_per_tick());
    if need as f64 > 0.8 * available as f64 {
        return Err(super::SoakError::Memory {
            ticks,
            per_tick: bytes_per_tick(),
            need,
            available,
        });
    }
    Ok(())
}

/// Loop latency and whole-tick percentiles per bucket of `bucket_s` seconds of ticks.
pub fn per_bucket(timing: &[TickTiming], bucket_s: u64) -> Vec<(u64, Percentiles, Percentiles)> {
    let n = (bucket_s * 1000).max(1) as usize;
    timing
        .chunks(n)
        .enumerate()
        .map(|(i, c)| {
            let lp = Percentiles::from_ns(c.iter().filter_map(TickTiming::loop_latency_ns));
            let tt = Percentiles::from_ns(c.iter().filter_map(|t| {
                qc_analysis::attribution::segments(t).map(|s| s.iter().sum::<u64>())
            }));
            (i as u64 * bucket_s, lp, tt)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64, rss: u64, fds: u64, shm: u64) -> ResourceSample {
        ResourceSample {
            t_s: t,
            processes: 5,
            rss_kib: rss,
            fds,
            shm_bytes: shm,
            ..ResourceSample::default()
        }
    }

    /// A 3 s soak sampled every second failed on a busy machine: the stages took 1.2 s to start,
    /// so the sample at 1 s of the sampler's clock (after its 0.5 s warm-up) still saw them
    /// opening their files. Timed from the ring's first release, that sample is start-up.
    #[test]
    fn the_warm_up_is_timed_from_the_rings_first_release() {
        let start_ns = 10_000_000_000u64;
        let mut samples: Vec<ResourceSample> =
            [(0.0, 10), (1.0, 30), (2.0, 40), (3.0, 40), (4.0, 40)]
                .iter()
                .map(|&(t, fds)| ResourceSample {
                    at_ns: start_ns + (t * 1e9) as u64,
                    ..s(t, 1000, fds, 0)
                })
                .collect();
        let on_sampler_clock = growth(&samples, 0.5, 3.0, 1024.0);
        assert!(!named(&on_sampler_clock, "open file descriptors").ok);
        let first_release = start_ns + 1_200_000_000;
        let g = growth_on_ring_clock(&mut samples, Some(first_release), 0.5, 3.0, 1024.0);
        assert!(named(&g, "open file descriptors").ok, "{g:?}");
        assert!((samples[2].t_s - 0.8).abs() < 1e-9);
    }

    fn named<'a>(g: &'a [Growth], name: &str) -> &'a Growth {
        g.iter().find(|g| g.name == name).unwrap()
    }

    #[test]
    fn flat_resources_pass_and_growth_fails_with_its_slope() {
        let flat: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000 + (i % 2) * 8, 40, 4096))
            .collect();
        let g = growth(&flat, 10.0, 1e9, 1024.0);
        assert!(g.iter().all(|g| g.ok), "{g:?}");
        assert!(g[0].slope_per_h.abs() < 1000.0, "{g:?}");
        // One fd leaked per sample: fails, and the slope says 720 fds/h.
        let leak: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000, 40 + i, 4096))
            .collect();
        let g = growth(&leak, 10.0, 1e9, 1024.0);
        let fds = named(&g, "open file descriptors");
        assert!(!fds.ok);
        assert!((fds.slope_per_h - 720.0).abs() < 1e-6, "{g:?}");
        // Memory: 100 KiB per sample over 17 samples after the warm-up > 1 MiB.
        let grow: Vec<_> = (0..20)
            .map(|i| s(i as f64 * 5.0, 50_000 + 100 * i, 40, 4096))
            .collect();
        assert!(!growth(&grow, 10.0, 1e9, 1024.0)[0].ok);
        assert!(growth(&grow, 10.0, 1e9, 4096.0)[0].ok);
        // Samples after the end of the ticks (the stages exiting: fewer processes and fds) do
        // not count.
        let mut teardown = flat.clone();
        teardown.push(ResourceSample {
            processes: 1,
            fds: 10,
            ..s(100.0, 20_000, 10, 0)
        });
        let g = growth(&teardown, 10.0, 99.0, 1024.0);
        assert_eq!(named(&g, "processes").last, 5.0, "{g:?}");
        assert!(
            named(&g, "resident memory").slope_per_h.abs() < 1000.0,
            "{g:?}"
        );
        let g = growth(&teardown, 10.0, 1e9, 1024.0);
        assert_eq!(named(&g, "processes").last, 1.0, "{g:?}");
    }

    #[test]
    fn a_soak_that_would_not_fit_in_memory_is_refused_with_the_figures() {
        let per = bytes_per_tick();
        assert!((300..400).contains(&per), "{per} bytes per tick");
        // An hour fits in 24 GiB; a day does not.
        let gib24 = 24u64 << 30;
        assert!(check_memory(3_600_000, gib24).is_ok());
        let e = check_memory(86_400_000, gib24).unwrap_err().to_string();
        assert!(
            e.contains("86400000 ticks") && e.contains("24.0 GiB available"),
            "{e}"
        );
    }

    #[test]
    fn the_memory_bound_grows_with_the_logs_chunks_after_the_warm_up() {
        assert_eq!(memory_bound_kib(1024, 0, 3600.0, 360.0), 1024.0);
        // 4000 chunks, 90 % of them after the warm-up, 0.5 KiB each.
        assert!((memory_bound_kib(1024, 4000, 3600.0, 360.0) - (1024.0 + 1800.0)).abs() < 1e-9);
    }

    #[test]
    fn buckets_split_the_ticks() {
        let t: Vec<TickTiming> = (0..2500u64)
            .map(|k| TickTiming {
                tick: k,
                plant_pub_ns: 1_000_000 * k + 10,
                cmd_recv_ns: 1_000_000 * k + 10 + if k < 1000 { 30_000 } else { 60_000 },
                ..TickTiming::default()
            })
            .collect();
        let b = per_bucket(&t, 1);
        assert_eq!(b.len(), 3);
        assert_eq!(b[2].0, 2);
        assert!((b[0].1.p50 - 30.0).abs() < 0.1 && (b[1].1.p50 - 60.0).abs() < 0.1);
    }
}
