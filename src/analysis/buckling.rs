//! Where the turf buckles (paper section 4.2.1, Fig. 8: "the main peaks of strain energy
//! correspond to the formation of consecutive buckled layers"): the local compressive
//! strain per band of relaxed height at every snapshot of a compression, the band where the
//! first buckle forms, the buckled bands and layers by strain 0.1 and their spacing.
//! Definitions and a measured example: docs/compression.md ("Where the turf buckles").
//!
//! Definition of the local strain. The relaxed turf (snapshot "relaxed") is cut into
//! `n = max(1, round(H / BAND_UM))` equal bands of relaxed height between the lowest tube
//! base `z_lo` and the highest tube end `z_hi` (`H = z_hi - z_lo`, so the bands are about
//! `BAND_UM` = 1 um high). Every tube is sampled at `POINTS_PER_ELEMENT` (8) points per
//! element of arc length; the material between two consecutive points is a segment, and
//! it belongs to the band that holds its relaxed mid-height. A segment's vertical extent is
//! its signed rise, `z(s_k+1) - z(s_k)`, in the relaxed state (`dz0`) and in the current
//! one (`dz`), the same material points. The local strain of band b is
//!
//!   eps_b = 1 - sum dz / sum dz0,
//!
//! both sums over every segment of every tube in band b (the shortening of the band's
//! material summed over the tubes over its relaxed vertical extent summed over the tubes).
//! A band compressed uniformly by a factor (1 - e) gives eps_b = e exactly; material that
//! folds back (a buckle) gives eps_b up to and beyond 1; a stretched band is negative. The
//! weighted mean sum_b eps_b D0_b / sum_b D0_b (D0_b = sum dz0 in band b) is the mean
//! shortening of the tubes (top minus base, summed over the tubes) over their relaxed
//! rises: the bands partition the shortening ([`Profile::mean_strain`]). A band without
//! relaxed rise (sum dz0 <= 0) has no strain (NaN).
//!
//! Buckled band: in a state whose mean local strain (weighted by the bands' relaxed
//! extents: the tubes' mean shortening) is m, band b is buckled when
//! eps_b >= max(`BUCKLE_MIN_STRAIN`, `BUCKLE_FACTOR` m) (0.05 and 1.5 m: the band has
//! shortened half as much again as the turf's material on average, and by at least 5 % of
//! its height). The mean, not the nominal strain: tubes the punch has not reached are not
//! shortened, so the mean is below the nominal strain by a share that varies from turf to
//! turf, and a localisation is judged against what the turf's material actually took.
//! A band "forms" at the first snapshot (in strain order) where it is buckled; the first
//! buckle is the band that forms first (the most strained if several form at one
//! snapshot). The buckled bands by strain 0.1 are those formed at a snapshot of strain
//! <= 0.1 (+1e-9); adjacent buckled bands make one layer, and the spacing of layers is the
//! distance between consecutive layer centres (relaxed height), compared with lambda.
//! The strain resolution is that of the snapshots (`compress.snapshot_every_strain`,
//! 0.01 by default).
//!
//! Strain-energy events (the paper's "main peaks of strain energy"): on the interval-mean
//! bending energy from strain `ENERGY_FROM` (0.005) on, a running maximum followed by a
//! fall of at least `ENERGY_DROP` (5 %) of the energy's largest rise since contact up to
//! strain 0.1 (largest energy minus the first sample's after contact); after an event the
//! search waits until the energy has risen again by that much above its lowest value, then
//! takes a new running maximum. An event lines up with a band
//! when a band forms at the first snapshot at or after the event's strain (the band is
//! seen buckled at the first snapshot after the energy fell).

use serde::Serialize;

use crate::model::{Scene, Tube};

/// Target height of a band of relaxed height, um (the bands are the relaxed turf height
/// over round(H / BAND_UM) bands).
pub const BAND_UM: f64 = 1.0;

/// Points per element at which a tube is sampled (8, as the half-wavelength).
pub const POINTS_PER_ELEMENT: usize = 8;

/// A band is buckled when its local strain is at least this factor times the mean local
/// strain of its state ([`Profile::mean_strain`]) ...
pub const BUCKLE_FACTOR: f64 = 1.5;

/// ... and at least this local strain (dimensionless).
pub const BUCKLE_MIN_STRAIN: f64 = 0.05;

/// Nominal strain by which the buckled bands are counted (the strain of sigma_b and
/// lambda).
pub const BUCKLED_BY: f64 = 0.1;

/// Smallest fall of the bending energy after a running maximum that makes a strain-energy
/// event, as a fraction of the energy's largest rise since first contact up to strain 0.1.
pub const ENERGY_DROP: f64 = 0.05;

/// Strain from which strain-energy events are searched (past the contact transients, as
/// the first stress peak: `measure::PEAK_FROM`).
pub const ENERGY_FROM: f64 = crate::analysis::measure::PEAK_FROM;

/// Bands of relaxed height.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bands {
    /// Lowest tube base of the relaxed turf, um.
    pub z_lo_um: f64,
    /// Height of each band, um.
    pub height_um: f64,
    /// Number of bands.
    pub n: usize,
}

impl Bands {
    /// The bands of a relaxed scene: `round(H / BAND_UM)` (at least 1) equal bands from the
    /// lowest base to the highest tube end.
    pub fn of(relaxed: &Scene) -> Bands {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for t in &relaxed.tubes {
            for i in 0..t.n_nodes() {
                let z = t.pos(i).z;
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        if !(hi > lo) {
            return Bands {
                z_lo_um: 0.0,
                height_um: BAND_UM,
                n: 1,
            };
        }
        let n = (((hi - lo) / BAND_UM).round() as usize).max(1);
        Bands {
            z_lo_um: lo,
            height_um: (hi - lo) / n as f64,
            n,
        }
    }

    /// The band holding relaxed height z (clamped to the first and last band).
    pub fn index(&self, z: f64) -> usize {
        let x = ((z - self.z_lo_um) / self.height_um).floor();
        if x < 0.0 {
            0
        } else {
            (x as usize).min(self.n - 1)
        }
    }

    /// Lower and upper relaxed height of band b, um.
    pub fn range(&self, b: usize) -> (f64, f64) {
        let lo = self.z_lo_um + b as f64 * self.height_um;
        (lo, lo + self.height_um)
    }

    /// Relaxed mid-height of band b, um.
    pub fn centre(&self, b: usize) -> f64 {
        self.z_lo_um + (b as f64 + 0.5) * self.height_um
    }
}

/// Heights of a tube at its sample points (arc length k L / (8 n), k = 0..=8 n), um.
fn sample_heights(tube: &Tube) -> Vec<f64> {
    let ne = tube.n_elem();
    let per = POINTS_PER_ELEMENT;
    (0..=ne * per)
        .map(|k| {
            let e = (k / per).min(ne - 1);
            let xi = (k - e * per) as f64 / per as f64;
            tube.eval(e, xi).0.z
        })
        .collect()
}

/// For each tube, the band of each segment (by its relaxed mid-height).
fn segment_bands(relaxed: &Scene, bands: &Bands) -> Vec<Vec<usize>> {
    relaxed
        .tubes
        .iter()
        .map(|t| {
            let z = sample_heights(t);
            z.windows(2)
                .map(|w| bands.index(0.5 * (w[0] + w[1])))
                .collect()
        })
        .collect()
}

/// The local strain profile of one state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// Label of the snapshot (`strain_0.0100`, ...; `final` for the final state).
    pub label: String,
    /// Nominal strain of the state (dimensionless).
    pub strain: f64,
    /// Local compressive strain of each band, base to top (dimensionless; NaN where the
    /// band has no relaxed rise).
    pub local: Vec<f64>,
    /// Relaxed vertical extent of each band summed over the tubes, um.
    pub relaxed_extent_um: Vec<f64>,
}

impl Profile {
    /// The mean local strain weighted by each band's relaxed extent: the tubes' summed
    /// shortening (top minus base) over their summed relaxed rise.
    pub fn mean_strain(&self) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (e, d0) in self.local.iter().zip(&self.relaxed_extent_um) {
            if e.is_finite() {
                num += e * d0;
                den += d0;
            }
        }
        num / den
    }

    /// Whether band b is buckled in this state (see the module header).
    pub fn buckled(&self, b: usize) -> bool {
        self.local[b] >= buckle_threshold(self.mean_strain())
    }
}

/// The local strain a band must reach to count as buckled in a state of mean local strain
/// `m`.
pub fn buckle_threshold(m: f64) -> f64 {
    BUCKLE_MIN_STRAIN.max(BUCKLE_FACTOR * m)
}

/// The local strain profile of `current` against `relaxed` (the same tubes, the same
/// material points), on `bands`. `label` names the state.
pub fn profile(relaxed: &Scene, current: &Scene, bands: &Bands, label: &str) -> Profile {
    let seg = segment_bands(relaxed, bands);
    let mut d0 = vec![0.0; bands.n];
    let mut d = vec![0.0; bands.n];
    for ((t0, t), sb) in relaxed.tubes.iter().zip(&current.tubes).zip(&seg) {
        let (z0, z) = (sample_heights(t0), sample_heights(t));
        for (k, &b) in sb.iter().enumerate() {
            d0[b] += z0[k + 1] - z0[k];
            d[b] += z[k + 1] - z[k];
        }
    }
    let local = d0
        .iter()
        .zip(&d)
        .map(|(a, c)| if *a > 0.0 { 1.0 - c / a } else { f64::NAN })
        .collect();
    Profile {
        label: label.to_string(),
        strain: crate::sim::stages::nominal_strain(current),
        local,
        relaxed_extent_um: d0,
    }
}

/// One buckled band: where and when it formed. Serialized as the array `[band, z_lo_um,
/// z_hi_um, formed_at_strain, local_strain]` (compact, and the same shape when no band
/// buckled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuckledBand {
    /// Band index, 0 at the base.
    pub band: usize,
    /// Relaxed height range of the band (lower, upper), um.
    pub range_um: (f64, f64),
    /// Nominal strain of the snapshot where it first was buckled (dimensionless).
    pub formed_at_strain: f64,
    /// Its local strain there (dimensionless).
    pub local_strain: f64,
}

impl Serialize for BuckledBand {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (
            self.band as f64,
            self.range_um.0,
            self.range_um.1,
            self.formed_at_strain,
            self.local_strain,
        )
            .serialize(s)
    }
}

impl Serialize for EnergyEvent {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (
            self.strain,
            self.energy_aj,
            self.drop_aj,
            self.new_bands as f64,
        )
            .serialize(s)
    }
}

/// Where a turf buckles during one compression.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Buckling {
    /// The bands of relaxed height.
    pub bands: Bands,
    /// The local strain profile at each strain snapshot and at the final state, in strain
    /// order.
    pub profiles: Vec<Profile>,
    /// The bands that were buckled at some snapshot, in the order they formed.
    pub formed: Vec<BuckledBand>,
    /// The first buckle (None when no band buckled).
    pub first: Option<BuckledBand>,
    /// Bands formed by nominal strain `BUCKLED_BY` (0.1).
    pub bands_by_0_1: usize,
    /// Layers (runs of adjacent buckled bands) formed by strain 0.1.
    pub layers_by_0_1: usize,
    /// Relaxed mid-height of each such layer (the mean of its bands' centres), um.
    pub layer_heights_um: Vec<f64>,
    /// Mean distance between consecutive layer centres, um (NaN with fewer than two
    /// layers).
    pub layer_spacing_um: f64,
    /// The strain-energy events of the compression (empty until
    /// [`Buckling::with_energy_events`]).
    pub energy_events: Vec<EnergyEvent>,
}

/// A strain-energy event: a main peak of the bending energy (see the module header).
/// Serialized as the array `[strain, energy_aj, drop_aj, new_bands]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyEvent {
    /// Interval-mean nominal strain of the peak (dimensionless).
    pub strain: f64,
    /// Bending energy at the peak, aJ.
    pub energy_aj: f64,
    /// Its fall to the lowest value before the energy rose again (or the series ended), aJ.
    pub drop_aj: f64,
    /// Bands that formed at the first snapshot at or after the peak's strain.
    pub new_bands: usize,
}

/// The strain-energy events of a series: (strain, energy at the peak in aJ, fall in aJ) of
/// every running maximum of the interval-mean bending energy, from strain
/// `ENERGY_FROM` on, followed by a fall of at least `ENERGY_DROP` of the energy's largest
/// rise since contact up to strain 0.1 (module header).
pub fn energy_events(series: &[crate::sim::Sample]) -> Vec<(f64, f64, f64)> {
    let after: Vec<(f64, f64)> = series
        .iter()
        .filter(|s| s.strain_mean > 0.0)
        .map(|s| (s.strain_mean, s.bending_energy_mean))
        .collect();
    let Some(&(_, base)) = after.first() else {
        return Vec::new();
    };
    let top = after
        .iter()
        .filter(|(e, _)| *e <= BUCKLED_BY)
        .map(|(_, u)| *u)
        .fold(f64::NEG_INFINITY, f64::max);
    let scale = ENERGY_DROP * (top - base);
    if !(scale > 0.0) {
        return Vec::new();
    }
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    let (mut max, mut max_e) = (f64::NEG_INFINITY, 0.0);
    // While falling after an event: the lowest energy since.
    let mut falling: Option<f64> = None;
    for &(e, u) in after.iter().filter(|(e, _)| *e >= ENERGY_FROM) {
        if let Some(low) = falling {
            if u < low {
                falling = Some(u);
                if let Some(last) = out.last_mut() {
                    last.2 = last.1 - u;
                }
            } else if u - low >= scale {
                falling = None;
                (max, max_e) = (u, e);
            }
            continue;
        }
        if u > max {
            (max, max_e) = (u, e);
        } else if max - u >= scale {
            out.push((max_e, max, max - u));
            falling = Some(u);
        }
    }
    out
}

impl Buckling {
    /// The layers' relaxed heights (um) as text: each with `decimals` decimals, joined by
    /// `sep` (the report's Markdown and CSV, `scene measure`).
    pub fn layer_heights_text(&self, decimals: usize, sep: &str) -> String {
        self.layer_heights_um
            .iter()
            .map(|h| format!("{h:.decimals$}"))
            .collect::<Vec<_>>()
            .join(sep)
    }

    /// The record with the strain-energy events of `series` attached, each with the
    /// number of bands formed at the first snapshot at or after its strain.
    pub fn with_energy_events(mut self, series: &[crate::sim::Sample]) -> Buckling {
        self.energy_events = energy_events(series)
            .into_iter()
            .map(|(strain, energy_aj, drop_aj)| {
                let at = self
                    .profiles
                    .iter()
                    .find(|p| p.strain >= strain)
                    .map(|p| p.strain);
                let new_bands = at.map_or(0, |a| {
                    self.formed
                        .iter()
                        .filter(|f| f.formed_at_strain == a)
                        .count()
                });
                EnergyEvent {
                    strain,
                    energy_aj,
                    drop_aj,
                    new_bands,
                }
            })
            .collect();
        self
    }

    /// (profile index, band) of every band where it formed.
    pub fn formed_marks(&self) -> Vec<(usize, usize)> {
        self.formed
            .iter()
            .filter_map(|f| {
                self.profiles
                    .iter()
                    .position(|p| p.strain == f.formed_at_strain)
                    .map(|i| (i, f.band))
            })
            .collect()
    }

    /// The profile at the snapshot nearest to nominal strain `e` (None without profiles).
    pub fn at(&self, e: f64) -> Option<&Profile> {
        self.profiles
            .iter()
            .min_by(|a, b| (a.strain - e).abs().total_cmp(&(b.strain - e).abs()))
    }
}

/// Where the turf buckles: the profiles of the strain snapshots (labels `strain_*`) and of
/// `last` (labelled `final`) against the snapshot `relaxed`, and the buckled bands. None
/// when there is no relaxed snapshot or the tubes do not match.
pub fn buckling(snapshots: &[(String, Scene)], last: &Scene) -> Option<Buckling> {
    let relaxed = &snapshots.iter().find(|(l, _)| l == "relaxed")?.1;
    if relaxed.tubes.len() != last.tubes.len()
        || relaxed
            .tubes
            .iter()
            .zip(&last.tubes)
            .any(|(a, b)| a.n_elem() != b.n_elem())
    {
        return None;
    }
    let bands = Bands::of(relaxed);
    let mut profiles: Vec<Profile> = snapshots
        .iter()
        .filter(|(l, _)| l.starts_with("strain_"))
        .map(|(l, s)| profile(relaxed, s, &bands, l))
        .collect();
    let fin = profile(relaxed, last, &bands, "final");
    // The final state is a profile of its own unless a snapshot was taken at it.
    if profiles
        .last()
        .is_none_or(|p| (p.strain - fin.strain).abs() > 1e-12)
    {
        profiles.push(fin);
    }
    profiles.sort_by(|a, b| a.strain.total_cmp(&b.strain));
    Some(analyse(bands, profiles))
}

/// The buckled bands and layers of a sequence of profiles (strain order) on `bands`.
pub fn analyse(bands: Bands, profiles: Vec<Profile>) -> Buckling {
    let mut formed: Vec<BuckledBand> = Vec::new();
    for p in &profiles {
        // Bands that form at this snapshot, the most strained first.
        let mut new: Vec<BuckledBand> = (0..bands.n)
            .filter(|&b| p.buckled(b) && !formed.iter().any(|f| f.band == b))
            .map(|b| BuckledBand {
                band: b,
                range_um: bands.range(b),
                formed_at_strain: p.strain,
                local_strain: p.local[b],
            })
            .collect();
        new.sort_by(|a, b| b.local_strain.total_cmp(&a.local_strain));
        formed.extend(new);
    }
    let mut by: Vec<usize> = formed
        .iter()
        .filter(|f| f.formed_at_strain <= BUCKLED_BY + 1e-9)
        .map(|f| f.band)
        .collect();
    by.sort_unstable();
    let mut layers: Vec<Vec<usize>> = Vec::new();
    for b in &by {
        match layers.last_mut() {
            Some(l) if *l.last().unwrap() + 1 == *b => l.push(*b),
            _ => layers.push(vec![*b]),
        }
    }
    let layer_heights_um: Vec<f64> = layers
        .iter()
        .map(|l| l.iter().map(|b| bands.centre(*b)).sum::<f64>() / l.len() as f64)
        .collect();
    let layer_spacing_um = if layer_heights_um.len() >= 2 {
        (layer_heights_um[layer_heights_um.len() - 1] - layer_heights_um[0])
            / (layer_heights_um.len() - 1) as f64
    } else {
        f64::NAN
    };
    Buckling {
        energy_events: Vec::new(),
        first: formed.first().copied(),
        bands_by_0_1: by.len(),
        layers_by_0_1: layers.len(),
        layer_heights_um,
        layer_spacing_um,
        formed,
        bands,
        profiles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Punch, Vec3};

    fn scene(tubes: Vec<Tube>, punch: Option<Punch>) -> Scene {
        Scene {
            params: Default::default(),
            cell: [1.0, 1.0],
            tubes,
            time: 0.0,
            step: 0,
            punch,
            generation: Default::default(),
            diagnostics: Default::default(),
            friction: Vec::new(),
        }
    }

    /// A tube of 100 elements of 0.1 um (10 um) whose material point at relaxed height
    /// (= arc length) s is at `map(s)` = (position, d position / ds).
    fn mapped(x0: f64, map: &dyn Fn(f64) -> (Vec3, Vec3)) -> Tube {
        let mut t = Tube::straight(Vec3::new(x0, 0.0, 0.0), Vec3::z(), 100, 0.1);
        for i in 0..=100 {
            let (r, dr) = map(i as f64 * 0.1);
            t.q[2 * i] = r + Vec3::new(x0, 0.0, 0.0);
            t.q[2 * i + 1] = dr;
        }
        t
    }

    /// The relaxed turf (four straight vertical tubes 10 um high) and a compressed one in
    /// which the material of each band in `folded` (relaxed height b..b+1 um) is folded
    /// into a sine of one period, its height shortened by `by` (fraction), the rest moved
    /// down rigidly; the punch at the new top, first contact at 10 um.
    fn turf(folded: &[usize], by: f64) -> (Scene, Scene) {
        let relaxed = scene(
            (0..4)
                .map(|k| mapped(0.25 * k as f64, &|s| (Vec3::new(0.0, 0.0, s), Vec3::z())))
                .collect(),
            None,
        );
        let lost_total = by * folded.len() as f64;
        let folded = folded.to_vec();
        let map = move |s: f64| {
            // Height lost below s and the rate of height with s.
            let mut lost = 0.0;
            let mut rate = 1.0;
            let mut x = (0.0, 0.0);
            for &b in &folded {
                let (lo, hi) = (b as f64, b as f64 + 1.0);
                if s >= hi {
                    lost += by;
                } else if s > lo {
                    let u = s - lo;
                    lost += by * u;
                    rate = 1.0 - by;
                    let k = std::f64::consts::TAU;
                    x = (
                        0.2 * crate::detmath::sin(k * u),
                        0.2 * k * crate::detmath::cos(k * u),
                    );
                }
            }
            (Vec3::new(x.0, 0.0, s - lost), Vec3::new(x.1, 0.0, rate))
        };
        let current = scene(
            (0..4).map(|k| mapped(0.25 * k as f64, &map)).collect(),
            Some(Punch {
                z: 10.0 - lost_total,
                speed: 3.0,
                z_first_contact: Some(10.0),
            }),
        );
        (relaxed, current)
    }

    #[test]
    fn a_folded_band_is_found_with_its_strain_and_the_rest_is_unstrained() {
        let (relaxed, current) = turf(&[6], 0.5);
        let bands = Bands::of(&relaxed);
        assert_eq!(bands.n, 10);
        assert!((bands.height_um - 1.0).abs() < 1e-12);
        let p = profile(&relaxed, &current, &bands, "strain_0.0500");
        assert!((p.strain - 0.05).abs() < 1e-12, "{}", p.strain);
        for (b, e) in p.local.iter().enumerate() {
            let want = if b == 6 { 0.5 } else { 0.0 };
            // Hermite interpolation of the sine fold: exact at the nodes, so every band
            // boundary (a node) carries the exact heights.
            assert!((e - want).abs() < 1e-9, "band {b}: {e}");
        }
        // The bands partition the shortening: the weighted mean is the nominal strain
        // (every tube reaches the punch).
        assert!((p.mean_strain() - 0.05).abs() < 1e-9);
        assert!(p.buckled(6) && !p.buckled(5) && !p.buckled(7));
    }

    #[test]
    fn buckled_bands_layers_and_their_spacing() {
        // Snapshots: at strain 0.03 band 9 folded (0.3 of it), at 0.06 bands 9 and 4, at
        // 0.09 bands 9, 4 and 3 (a layer of two), at 0.12 also band 1 (after 0.1).
        let mut snaps = Vec::new();
        let (relaxed, _) = turf(&[], 0.0);
        snaps.push(("relaxed".to_string(), relaxed));
        for (label, folded) in [
            ("strain_0.0300", vec![9]),
            ("strain_0.0600", vec![4, 9]),
            ("strain_0.0900", vec![3, 4, 9]),
            ("strain_0.1200", vec![1, 3, 4, 9]),
        ] {
            let (_, c) = turf(&folded, 0.3);
            snaps.push((label.to_string(), c));
        }
        let last = snaps.last().unwrap().1.clone();
        let b = buckling(&snaps, &last).unwrap();
        // Four snapshots; the final state is the last snapshot.
        assert_eq!(b.profiles.len(), 4);
        let first = b.first.unwrap();
        assert_eq!(first.band, 9);
        assert!((first.formed_at_strain - 0.03).abs() < 1e-12);
        assert!((first.range_um.0 - 9.0).abs() < 1e-9 && (first.range_um.1 - 10.0).abs() < 1e-9);
        let order: Vec<usize> = b.formed.iter().map(|f| f.band).collect();
        // Band 4 is at 0.3 local strain at 0.06 (threshold 0.09); at 0.09 band 3 joins.
        assert_eq!(order, vec![9, 4, 3, 1]);
        assert_eq!(b.bands_by_0_1, 3);
        assert_eq!(b.layers_by_0_1, 2);
        assert_eq!(b.layer_heights_um.len(), 2);
        assert!(
            (b.layer_heights_um[0] - 4.0).abs() < 1e-9
                && (b.layer_heights_um[1] - 9.5).abs() < 1e-9
        );
        assert!((b.layer_spacing_um - 5.5).abs() < 1e-9);
        // A band compressed as much as the turf's material on average is not buckled.
        assert!(buckle_threshold(0.1) > 0.1 && buckle_threshold(0.01) == BUCKLE_MIN_STRAIN);
    }

    #[test]
    fn energy_events_are_the_main_falls_of_the_bending_energy() {
        use crate::sim::Sample;
        // Rise from 100 to 200 aJ by strain 0.02, fall to 180, a 0.5 aJ wiggle, rise to
        // 260 by 0.06, fall to 250, rise to 288 at 0.1 and on. The largest rise by 0.1 is
        // 288 - 102.5 (the first sample, at 0.0005): events are falls of 9.3 aJ or more,
        // the two falls (20 and 10 aJ), not the wiggle.
        let u = |e: f64| -> f64 {
            if e <= 0.02 {
                100.0 + 5000.0 * e
            } else if e <= 0.025 {
                200.0 - 4000.0 * (e - 0.02)
            } else if e <= 0.03 {
                180.0 + 200.0 * (0.0025 - (e - 0.0275).abs())
            } else if e <= 0.06 {
                180.0 + (80.0 / 0.03) * (e - 0.03)
            } else if e <= 0.062 {
                260.0 - 5000.0 * (e - 0.06)
            } else {
                250.0 + 1000.0 * (e - 0.062)
            }
        };
        let series: Vec<Sample> = (1..=220)
            .map(|i| {
                let e = i as f64 * 0.0005;
                Sample {
                    strain_mean: e,
                    bending_energy_mean: u(e),
                    ..Default::default()
                }
            })
            .collect();
        let ev = energy_events(&series);
        assert_eq!(ev.len(), 2, "{ev:?}");
        assert!(
            (ev[0].0 - 0.02).abs() < 1e-9 && (ev[0].2 - 20.0).abs() < 1e-6,
            "{ev:?}"
        );
        assert!(
            (ev[1].0 - 0.06).abs() < 1e-9 && (ev[1].2 - 10.0).abs() < 1e-6,
            "{ev:?}"
        );
        // Lined up with bands: one band forms at the snapshot of strain 0.03 (after the
        // first event), two at 0.09 (the first snapshot after the second).
        let (relaxed, _) = turf(&[], 0.0);
        let mut snaps = vec![("relaxed".to_string(), relaxed)];
        for (label, folded) in [
            ("strain_0.0100", vec![]),
            ("strain_0.0300", vec![9]),
            ("strain_0.0900", vec![2, 5, 9]),
        ] {
            let (_, c) = turf(&folded, 0.3);
            snaps.push((label.to_string(), c));
        }
        let last = snaps.last().unwrap().1.clone();
        let b = buckling(&snaps, &last).unwrap().with_energy_events(&series);
        let lined: Vec<usize> = b.energy_events.iter().map(|e| e.new_bands).collect();
        assert_eq!(lined, vec![1, 2]);
    }

    #[test]
    fn no_relaxed_snapshot_no_buckling() {
        let (relaxed, _) = turf(&[], 0.0);
        assert!(buckling(&[], &relaxed).is_none());
    }
}
