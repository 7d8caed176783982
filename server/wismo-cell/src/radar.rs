//! The simulated infrared radar over a table (the paper's "Sensor-systems"): it scans a surveyed
//! region periodically and reports obstacles that appear, move and vanish there, as boxes
//! inflated by its uncertainty.
//!
//! Fixed objects are modelled in advance, so the radar reports only bodies the model lacks.
//! Each box face is measured with a uniform error within ±`noise_m` (seeded, deterministic).
//! A report is the measured box grown by seven noise bounds: one makes it contain the true box,
//! the rest is hysteresis, so a box that stands still is reported once and not again on every
//! scan. A track whose body would leave its report before the next scan (1.5 periods at the
//! measured velocity) is reported again, as the box swept over the next two periods; a jump
//! faster than 1 m/s is taken as the body put elsewhere.

use std::collections::BTreeMap;

use wismo_action::{RadarBox, RadarEvent, RadarReport};
use wismo_robot::{Point3, RadarSpec, Vec3};

#[derive(Clone, Debug)]
struct Track {
    reported: RadarBox,
    measured_centre: Point3,
    time_s: f64,
}

/// The simulated radar: its configuration, noise generator and tracks.
#[derive(Clone, Debug)]
pub struct Radar {
    spec: RadarSpec,
    rng: u64,
    tracks: BTreeMap<String, Track>,
    next_scan_s: f64,
}

/// Speeds above this between two scans are taken as a body put elsewhere, not moving, m/s.
const MAX_TRACKED_SPEED_M_S: f64 = 1.0;

impl Radar {
    /// A radar as the world configures it; the first scan is at time 0.
    pub fn new(spec: RadarSpec) -> Self {
        Self {
            rng: spec.seed ^ 0x9E37_79B9_7F4A_7C15,
            spec,
            tracks: BTreeMap::new(),
            next_scan_s: 0.0,
        }
    }

    /// The configuration.
    pub fn spec(&self) -> &RadarSpec {
        &self.spec
    }

    /// The surveyed region.
    pub fn region(&self) -> RadarBox {
        RadarBox {
            min_m: self.spec.region_min_m,
            max_m: self.spec.region_max_m,
        }
    }

    /// The boxes currently reported per track, sorted by name.
    pub fn tracks(&self) -> impl Iterator<Item = (&str, &RadarBox)> {
        self.tracks.iter().map(|(n, t)| (n.as_str(), &t.reported))
    }

    /// Whether a scan is due at `time_s`.
    pub fn due(&self, time_s: f64) -> bool {
        time_s + 1e-9 >= self.next_scan_s
    }

    /// Uniform in [-1, 1] (SplitMix64).
    fn unit(&mut self) -> f64 {
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    /// Scans at `time_s`: `bodies` are the actual unmodelled bodies as (name, world AABB).
    /// Only those touching the surveyed region are seen.
    pub fn scan(&mut self, time_s: f64, bodies: &[(String, RadarBox)]) -> RadarReport {
        let noise = self.spec.noise_m;
        let region = self.region();
        let mut seen: BTreeMap<&str, RadarBox> = BTreeMap::new();
        for (name, aabb) in bodies {
            if !region.intersects(aabb) {
                continue;
            }
            let mut m = *aabb;
            for k in 0..3 {
                m.min_m[k] += noise * self.unit();
                m.max_m[k] += noise * self.unit();
            }
            seen.insert(name.as_str(), m);
        }
        self.track_seen(time_s, seen)
    }

    /// Tracks boxes another sensor measured at `time_s` (a driver's perception), as a scan
    /// does its own measurements: `measured` are (track, measured box), each within the
    /// configured noise bound of the true box; only those touching the surveyed region count.
    pub fn track(&mut self, time_s: f64, measured: &[(String, RadarBox)]) -> RadarReport {
        let region = self.region();
        let seen = measured
            .iter()
            .filter(|(_, m)| region.intersects(m))
            .map(|(name, m)| (name.as_str(), *m))
            .collect();
        self.track_seen(time_s, seen)
    }

    /// The tracks updated from the boxes seen at `time_s`: what appeared, moved or vanished.
    fn track_seen(&mut self, time_s: f64, seen: BTreeMap<&str, RadarBox>) -> RadarReport {
        let period = self.spec.scan_period_s;
        while self.next_scan_s <= time_s + 1e-9 {
            self.next_scan_s += period;
        }
        let noise = self.spec.noise_m;
        let mut events = Vec::new();
        let gone: Vec<String> = self
            .tracks
            .keys()
            .filter(|k| !seen.contains_key(k.as_str()))
            .cloned()
            .collect();
        for track in gone {
            self.tracks.remove(&track);
            events.push(RadarEvent::Vanished { track });
        }
        for (name, measured) in seen {
            // The true box lies within the measurement grown by the noise bound.
            let certain = measured.grown(noise);
            let report_of = |velocity: Vec3| {
                let base = measured.grown(7.0 * noise);
                let ahead = velocity * (2.0 * period);
                let shifted = RadarBox {
                    min_m: base.min_m + ahead,
                    max_m: base.max_m + ahead,
                };
                base.union(&shifted)
            };
            match self.tracks.get_mut(name) {
                None => {
                    let reported = report_of(Vec3::zeros());
                    self.tracks.insert(
                        name.to_owned(),
                        Track {
                            reported,
                            measured_centre: measured.centre(),
                            time_s,
                        },
                    );
                    events.push(RadarEvent::Appeared {
                        track: name.to_owned(),
                        reported,
                    });
                }
                Some(t) => {
                    let dt = (time_s - t.time_s).max(1e-9);
                    let mut v = (measured.centre() - t.measured_centre) / dt;
                    if v.norm() > MAX_TRACKED_SPEED_M_S {
                        v = Vec3::zeros();
                    }
                    // Keep the last report while it holds the body until the next scan is
                    // mapped (1.5 periods at the measured speed).
                    let ahead = v * (1.5 * period);
                    let until_next = certain.union(&RadarBox {
                        min_m: certain.min_m + ahead,
                        max_m: certain.max_m + ahead,
                    });
                    if t.reported.contains(&until_next) {
                        continue;
                    }
                    let reported = report_of(v);
                    *t = Track {
                        reported,
                        measured_centre: measured.centre(),
                        time_s,
                    };
                    events.push(RadarEvent::Moved {
                        track: name.to_owned(),
                        reported,
                    });
                }
            }
        }
        RadarReport { time_s, events }
    }
}
