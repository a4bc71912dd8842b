//! The localizer of a venue: the floor is part of the state. Each floor still in question
//! has its own cloud (a [`PhoneLocalizer`] on that floor's maps) and a probability; every
//! Wi-Fi scan weighs the floors by how well each floor's Wi-Fi maps explain it (which access
//! points are heard at all, and how strongly), and a floor whose probability falls below
//! [`PhoneConfig::floor_drop_probability`] is dropped. The estimate is the likeliest floor's,
//! tagged with that floor's ordinal and probability.
//!
//! **The floor evidence of a scan** is the predictive likelihood of its fresh entries on each
//! floor, averaged over where the walker is — every floor's cloud in proportion to its floor's
//! probability, each point taken to every floor at its longitude and latitude (or, before the
//! floors have clouds, over each floor's plan): per place, every heard BSSID the floor maps scores log p_detect + log t_ν of
//! its RSSI; a heard BSSID the floor does not map scores log [`UNMAPPED_DETECTION`] + log of a
//! uniform RSSI density over [`RSSI_SPAN_DB`]; every mapped BSSID not heard scores
//! log(1 − p_detect). Unlike the tracking likelihood (which compares places of one floor and
//! can ignore what a floor does not map), these terms cover every BSSID of every floor, so
//! floors compare. The scan's evidence is tempered by its readings' correlation and its time
//! since the previous scan, as the tracking likelihood is, and by
//! [`PhoneConfig::floor_temper`].
//!
//! **Floor changes** go through the venue's connectors: when the likeliest floor's estimate
//! enters a connector's footprint, the floors it joins open (a cloud each, where the
//! connector stands there, at [`PhoneConfig::floor_change_probability`]) and stay in question
//! until the walker leaves it; meanwhile the barometer, when there is one, weighs each floor
//! by the height change since the connector was entered (the smoothed pressure's change ×
//! [`METRES_PER_HPA`]; relative over the transit, so the weather's drift and the phone's
//! offset cancel) against the floors' elevation differences, with
//! [`PhoneConfig::baro_sigma_m`].
//!
//! A single-floor venue runs one cloud and computes no floor evidence: it is the
//! [`PhoneLocalizer`] with estimates tagged with the floor.

use super::wifi::{WifiModel, fresh_entries, scan_temper};
use super::{Particle, PhoneConfig, PhoneLocalizer, PhoneMaps, PhoneStats};
use crate::event::{Bssid, PositionEstimate, SensorEvent, TimeNs, WifiScan};
use crate::gait::track::StepModel;
use crate::geometry::Vec2;
use crate::venue::{Connector, FloorInfo, Venue};
use alloc::string::String;
use alloc::sync::Arc;
use alloc::vec::Vec;

/// Probability that a scan on a floor hears a BSSID the floor's maps do not hold, at one place.
pub const UNMAPPED_DETECTION: f64 = 0.02;
/// Width of the RSSI range a heard BSSID the floor does not map is spread over (dB).
pub const RSSI_SPAN_DB: f64 = 60.0;
/// Most places a floor's evidence is averaged over (the cloud is sub-sampled by weight).
pub const EVIDENCE_POINTS: usize = 48;
/// Most places of a floor's plan its evidence is averaged over before it has a cloud.
pub const LATTICE_POINTS: usize = 256;

/// One floor as the venue localizer reads it.
#[derive(Debug)]
pub struct FloorMaps {
    pub info: FloorInfo,
    pub maps: Arc<PhoneMaps>,
    /// The step model its surveys fitted.
    pub model: StepModel,
    /// Places spread over the plan (m): where a floor's evidence is averaged before it has a
    /// cloud.
    lattice: Vec<Vec2>,
}

/// A venue's maps, loaded once and shared.
#[derive(Debug)]
pub struct VenueMaps {
    pub id: String,
    pub map_version: u64,
    /// In ascending ordinal.
    pub floors: Vec<FloorMaps>,
    pub connectors: Vec<Connector>,
}

/// Up to [`LATTICE_POINTS`] places inside `maps`' plan, on a square lattice.
fn plan_lattice(maps: &PhoneMaps) -> Vec<Vec2> {
    let b = maps.plan.bounds();
    let area = (b.width() * b.height()).max(1.0);
    let mut cell = libm::sqrt(area / LATTICE_POINTS as f64).max(1.0);
    loop {
        let (nx, ny) = (libm::ceil(b.width() / cell) as usize, libm::ceil(b.height() / cell) as usize);
        let pts: Vec<Vec2> = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| Vec2::new(b.min.x + (i as f64 + 0.5) * cell, b.min.y + (j as f64 + 0.5) * cell))
            .filter(|p| maps.is_inside(*p))
            .collect();
        // A plan that fills a small share of its box gets a finer lattice, down to 1 m.
        if pts.len() >= LATTICE_POINTS / 4 || cell <= 1.0 {
            return pts;
        }
        cell = (cell * 0.7).max(1.0);
    }
}

impl VenueMaps {
    /// The maps of `floors` (each floor's info, maps and step model), sorted by ordinal.
    pub fn new(
        id: String,
        map_version: u64,
        floors: Vec<(FloorInfo, Arc<PhoneMaps>, StepModel)>,
        connectors: Vec<Connector>,
    ) -> VenueMaps {
        let mut floors: Vec<FloorMaps> = floors
            .into_iter()
            .map(|(info, maps, model)| FloorMaps { lattice: plan_lattice(&maps), info, maps, model })
            .collect();
        floors.sort_by_key(|f| f.info.ordinal);
        VenueMaps { id, map_version, floors, connectors }
    }

    /// A venue of one floor (ordinal 0, named after the plan, no georeference).
    pub fn single(maps: Arc<PhoneMaps>, model: StepModel) -> VenueMaps {
        let name = maps.plan.floor_id.clone();
        let info = FloorInfo { ordinal: 0, name: name.clone(), elevation_m: None, georeference: None };
        VenueMaps::new(name, 0, alloc::vec![(info, maps, model)], Vec::new())
    }

    /// The maps of a decoded venue; each floor's step model from its provenance.
    pub fn from_venue(v: Venue) -> VenueMaps {
        let floors = v
            .floors
            .into_iter()
            .map(|f| {
                let model = f.map.provenance.step_model.unwrap_or(StepModel::DEFAULT);
                (f.info, Arc::new(PhoneMaps::from_bundle(f.map)), model)
            })
            .collect();
        VenueMaps::new(v.id, v.map_version, floors, v.connectors)
    }

    /// The index of the floor with `ordinal`.
    pub fn floor_index(&self, ordinal: i32) -> Option<usize> {
        self.floors.binary_search_by_key(&ordinal, |f| f.info.ordinal).ok()
    }

    /// `p` on floor `from` expressed on floor `to` (indices): the same place on the globe, or
    /// the same metres when neither floor is georeferenced.
    pub fn transfer(&self, from: usize, to: usize, p: Vec2) -> Option<Vec2> {
        let (a, b) = (self.floors.get(from)?, self.floors.get(to)?);
        crate::venue::transfer_between(
            a.info.georeference.as_ref(),
            b.info.georeference.as_ref(),
            from == to,
            p,
        )
    }

    /// The scan correlation the floors' surveys measured, averaged (the one temper of a
    /// scan's floor evidence).
    fn scan_correlation(&self, cfg: &PhoneConfig) -> f64 {
        let rho: Vec<f64> = self.floors.iter().filter_map(|f| f.maps.scan_correlation).collect();
        cfg.wifi_correlation.unwrap_or(if rho.is_empty() {
            super::DEFAULT_WIFI_CORRELATION
        } else {
            rho.iter().sum::<f64>() / rho.len() as f64
        })
    }
}

/// A floor still in question.
#[derive(Debug)]
struct Track {
    loc: PhoneLocalizer,
    /// Log-probability of the floor, normalised over the tracks.
    log_p: f64,
    /// The barometer's current term in `log_p` (replaced, not added, at each pressure
    /// sample: successive samples measure one height change).
    baro_ll: f64,
}

/// A walk through a connector: where it was entered, and the pressure there.
#[derive(Debug, Clone, Copy)]
struct Transit {
    connector: usize,
    /// The floor (index) it was entered from.
    from: usize,
    /// The smoothed pressure when it was entered (hPa), once one was measured.
    p_ref_hpa: Option<f64>,
}

/// Height change per hPa near sea level (m): dz = −dp / (ρ g), ρ = 1.2 kg/m³.
pub const METRES_PER_HPA: f64 = 8.5;
/// Time constant of the pressure's smoothing (s).
const PRESSURE_TAU_S: f64 = 1.0;

/// The venue localizer.
#[derive(Debug)]
pub struct VenueLocalizer {
    venue: Arc<VenueMaps>,
    cfg: PhoneConfig,
    /// Per floor (index of [`VenueMaps::floors`]): its cloud and probability, `None` once ruled
    /// out (or before a start).
    tracks: Vec<Option<Track>>,
    /// The scans the floor evidence uses (the trackers' own rules).
    gate: WifiModel,
    gate_stats: PhoneStats,
    last_imu_t: Option<TimeNs>,
    best: Option<usize>,
    last: Option<PositionEstimate>,
    rho: f64,
    /// The pressure, smoothed (hPa), and its time.
    pressure: Option<(TimeNs, f64)>,
    transit: Option<Transit>,
    /// Each floor's estimate from the event being pushed.
    out: Vec<Option<PositionEstimate>>,
}

/// The Student-t density of ν degrees of freedom with its normalising constant (found once).
struct StudentT {
    nu: f64,
    /// log Γ((ν+1)/2) − log Γ(ν/2) − ½ log(νπ).
    log_c: f64,
}

impl StudentT {
    fn new(nu: f64) -> StudentT {
        let log_c = libm::lgamma(0.5 * (nu + 1.0))
            - libm::lgamma(0.5 * nu)
            - 0.5 * libm::log(nu * core::f64::consts::PI);
        StudentT { nu, log_c }
    }

    /// log t_ν(r; 0, var).
    fn log_density(&self, r: f64, var: f64) -> f64 {
        let nu = self.nu;
        self.log_c - 0.5 * libm::log(var) - 0.5 * (nu + 1.0) * libm::log(1.0 + r * r / (var * nu))
    }
}

/// log of the mean of exp(v) (−∞ for none).
fn log_mean_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + libm::log(v.iter().map(|x| libm::exp(x - m)).sum::<f64>() / v.len() as f64)
}

/// The floor evidence (untempered log-likelihood) of the fresh entries `heard` (BSSID, RSSI
/// dBm) on the floor of `maps`, averaged over `points` (see the module docs).
pub fn floor_scan_loglik(
    maps: &PhoneMaps,
    heard: &[(Bssid, f64)],
    points: &[Vec2],
    cfg: &PhoneConfig,
) -> f64 {
    if points.is_empty() {
        return f64::NEG_INFINITY;
    }
    let fields = maps.wifi.fields();
    let mut detected = alloc::vec![false; fields.len()];
    let mut mapped: Vec<(usize, f64)> = Vec::with_capacity(heard.len());
    let mut unmapped = 0usize;
    for &(b, z) in heard {
        match maps.wifi.index_of(b) {
            Some(k) if !detected[k] => {
                detected[k] = true;
                mapped.push((k, z));
            }
            Some(_) => {}
            None => unmapped += 1,
        }
    }
    let unmapped_ll = unmapped as f64 * (libm::log(UNMAPPED_DETECTION) - libm::log(RSSI_SPAN_DB));
    let t = StudentT::new(cfg.wifi_nu);
    let p_detect = |pr: crate::field::wifi::WifiPrediction| {
        pr.p_detect.clamp(UNMAPPED_DETECTION, 1.0 - UNMAPPED_DETECTION)
    };
    let per_point: Vec<f64> = points
        .iter()
        .map(|&p| {
            let mut ll = unmapped_ll;
            // Non-detections first, then the readings (each field predicted once per place).
            for (f, _) in fields.iter().zip(&detected).filter(|(_, d)| !**d) {
                ll += libm::log1p(-p_detect(f.predict(p)));
            }
            for &(k, z) in &mapped {
                let pr = fields[k].predict(p);
                ll += libm::log(p_detect(pr))
                    + t.log_density(z - pr.mean_dbm, pr.var_db2 + cfg.wifi_extra_var_db2);
            }
            ll
        })
        .collect();
    log_mean_exp(&per_point)
}

/// The mean of a polygon's exterior vertices (m).
fn polygon_centre(p: &crate::geometry::Polygon) -> Vec2 {
    let n = p.exterior.len().max(1) as f64;
    let (sx, sy) = p.exterior.iter().fold((0.0, 0.0), |(x, y), q| (x + q.x, y + q.y));
    Vec2::new(sx / n, sy / n)
}

/// Up to `n` particles' positions, drawn systematically by weight (a fixed offset: no draw).
fn weighted_points(particles: &[Particle], weights: &[f64], n: usize) -> Vec<Vec2> {
    if particles.is_empty() {
        return Vec::new();
    }
    if weights.len() != particles.len() || particles.len() <= n {
        return particles.iter().map(|q| q.p).collect();
    }
    let step = 1.0 / n as f64;
    let (mut u, mut acc, mut i) = (0.5 * step, weights[0], 0);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        while acc < u && i + 1 < particles.len() {
            i += 1;
            acc += weights[i];
        }
        out.push(particles[i].p);
        u += step;
    }
    out
}

impl VenueLocalizer {
    /// A localizer over `venue`'s floors, every floor in question: with `cfg.global` each
    /// starts globally from the first informative scan; otherwise the positions start with
    /// [`set_position`](Self::set_position).
    pub fn new(venue: Arc<VenueMaps>, cfg: PhoneConfig) -> VenueLocalizer {
        let rho = venue.scan_correlation(&cfg);
        let mut v = VenueLocalizer {
            tracks: (0..venue.floors.len()).map(|_| None).collect(),
            venue,
            cfg,
            gate: WifiModel::default(),
            gate_stats: PhoneStats::default(),
            last_imu_t: None,
            best: None,
            last: None,
            rho,
            pressure: None,
            transit: None,
            out: Vec::new(),
        };
        // Every floor from the start: before a known start the trackers only warm up their
        // orientation and gait on the samples; a global start draws on each floor.
        let all: Vec<usize> = (0..v.venue.floors.len()).collect();
        v.open(&all);
        v
    }

    /// A new tracker on floor `i` (index) at log-probability `log_p`.
    fn track(&self, i: usize, log_p: f64) -> Track {
        let f = &self.venue.floors[i];
        Track { loc: PhoneLocalizer::new(Arc::clone(&f.maps), self.cfg, &f.model), log_p, baro_ll: 0.0 }
    }

    fn open(&mut self, floors: &[usize]) {
        let log_p = -libm::log(floors.len().max(1) as f64);
        for &i in floors {
            self.tracks[i] = Some(self.track(i, log_p));
        }
        self.best = floors.first().copied();
    }

    /// Keeps only floor `floor` (index) in question, with its cloud as it is.
    pub fn restrict_to(&mut self, floor: usize) {
        if floor >= self.tracks.len() {
            return;
        }
        for (i, t) in self.tracks.iter_mut().enumerate() {
            if i != floor {
                *t = None;
            }
        }
        if self.tracks[floor].is_none() {
            self.open(&[floor]);
        }
        if let Some(t) = &mut self.tracks[floor] {
            t.log_p = 0.0;
        }
        self.best = Some(floor);
    }

    pub fn venue(&self) -> &Arc<VenueMaps> {
        &self.venue
    }

    /// Starts (or restarts) tracking at `p` (m) with `sigma_m` spread, `p` given in the frame
    /// of floor `floor` (index). With `floor_known` the walker is on that floor; otherwise on
    /// any floor where that place lies inside the plan (the same longitude and latitude),
    /// each equally likely.
    pub fn set_position(&mut self, t_ns: TimeNs, floor: usize, p: Vec2, sigma_m: f64, floor_known: bool) {
        if floor >= self.venue.floors.len() {
            return;
        }
        let mut at: Vec<(usize, Vec2)> = if floor_known {
            alloc::vec![(floor, p)]
        } else {
            (0..self.venue.floors.len())
                .filter_map(|i| Some((i, self.venue.transfer(floor, i, p)?)))
                .filter(|(i, q)| self.venue.floors[*i].maps.is_inside(*q))
                .collect()
        };
        if at.is_empty() {
            at.push((floor, p));
        }
        // The floors of the start keep their trackers (warmed up on the samples so far).
        for (i, t) in self.tracks.iter_mut().enumerate() {
            if !at.iter().any(|a| a.0 == i) {
                *t = None;
            }
        }
        let closed: Vec<usize> = at.iter().map(|a| a.0).filter(|&i| self.tracks[i].is_none()).collect();
        for i in closed {
            self.tracks[i] = Some(self.track(i, 0.0));
        }
        // Each floor as likely as its path prior makes the start: people walk where the
        // surveys walked.
        for &(i, q) in &at {
            let level = self.venue.floors[i].maps.walkable.as_ref().map_or(1, |w| w.level(q));
            let prior = self.cfg.path_prior_weight(level);
            if let Some(t) = &mut self.tracks[i] {
                t.loc.set_position(t_ns, q, sigma_m);
                t.log_p = libm::log(prior);
            }
        }
        self.normalise_floors();
        self.best = self.likeliest();
        self.transit = None;
        self.last = None;
        self.last = self.best_estimate(t_ns);
    }

    /// The floors in question: (index, probability), in ascending ordinal.
    pub fn floor_probabilities(&self) -> Vec<(usize, f64)> {
        self.tracks.iter().enumerate().filter_map(|(i, t)| Some((i, libm::exp(t.as_ref()?.log_p)))).collect()
    }

    fn likeliest(&self) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, t) in self.tracks.iter().enumerate() {
            if let Some(t) = t
                && best.is_none_or(|(_, lp)| t.log_p > lp)
            {
                best = Some((i, t.log_p));
            }
        }
        best.map(|b| b.0)
    }

    /// The likeliest floor's localizer.
    pub fn localizer(&self) -> Option<&PhoneLocalizer> {
        self.tracks.get(self.best?)?.as_ref().map(|t| &t.loc)
    }

    pub fn estimate(&self) -> Option<PositionEstimate> {
        self.last
    }

    pub fn particles(&self) -> &[Particle] {
        self.localizer().map_or(&[], PhoneLocalizer::particles)
    }

    /// The likeliest floor's counters.
    pub fn stats(&self) -> PhoneStats {
        self.localizer().map(PhoneLocalizer::stats).unwrap_or_default()
    }

    /// The likeliest floor (index), when any is in question.
    pub fn floor(&self) -> Option<usize> {
        self.best
    }

    /// Moves every floor's cloud by one step ([`PhoneLocalizer::apply_step`]).
    pub fn apply_step(
        &mut self,
        t: TimeNs,
        length: f64,
        heading: f64,
    ) -> Result<(), crate::event::EventError> {
        for tr in self.tracks.iter_mut().flatten() {
            tr.loc.apply_step(t, length, heading)?;
        }
        let best = self.best;
        if let Some(e) = best.and_then(|b| self.tracks[b].as_ref()?.loc.estimate()) {
            self.last = Some(self.tag(best.unwrap_or(0), e));
        }
        Ok(())
    }

    /// `e` of floor `i`, tagged with the floor and its probability, in time order.
    fn tag(&self, i: usize, mut e: PositionEstimate) -> PositionEstimate {
        e.floor = Some(self.venue.floors[i].info.ordinal);
        e.floor_probability = self.tracks[i].as_ref().map(|t| libm::exp(t.log_p));
        if let Some(l) = self.last {
            e.t_ns = e.t_ns.max(l.t_ns);
        }
        e
    }

    fn best_estimate(&self, t: TimeNs) -> Option<PositionEstimate> {
        let b = self.best?;
        let mut e = self.tracks[b].as_ref()?.loc.estimate()?;
        e.t_ns = e.t_ns.max(t);
        Some(self.tag(b, e))
    }

    /// Feeds one event to every floor in question; returns the likeliest floor's new estimate
    /// (or its last one when the likeliest floor changed).
    pub fn push(&mut self, ev: &SensorEvent) -> Option<PositionEstimate> {
        let before = self.best;
        if ev.validate().is_ok() {
            match ev {
                SensorEvent::Accel(_) | SensorEvent::Gyro(_) | SensorEvent::Mag(_) => {
                    self.last_imu_t = Some(self.last_imu_t.map_or(ev.t_ns(), |l| l.max(ev.t_ns())));
                }
                SensorEvent::Wifi(scan) => self.weigh_floors(scan),
                SensorEvent::Pressure(p) => self.pressure_sample(p.t_ns, p.hpa as f64),
                _ => {}
            }
        }
        let several = self.tracks.iter().flatten().count() > 1;
        let mut moved = false;
        // (One estimate slot per floor, kept between pushes: no allocation per sample.)
        self.out.clear();
        self.out.resize(self.tracks.len(), None);
        for (i, tr) in self.tracks.iter_mut().enumerate() {
            if let Some(tr) = tr {
                self.out[i] = tr.loc.push(ev);
                let ev = tr.loc.take_motion_evidence();
                if several && ev != 0.0 {
                    tr.log_p += self.cfg.floor_motion_temper * ev;
                    moved = true;
                }
            }
        }
        if moved && self.cfg.floor_motion_temper != 0.0 {
            self.normalise_floors();
        }
        let b0 = self.likeliest()?;
        let e0 = self.out[b0];
        if let Some(l) = e0.or_else(|| self.tracks[b0].as_ref()?.loc.estimate()) {
            self.follow_connectors(b0, l);
        }
        self.best = self.likeliest();
        let b = self.best?;
        let e = match e0 {
            Some(e) if b == b0 => Some(self.tag(b, e)),
            _ if before != self.best => self.best_estimate(ev.t_ns()),
            _ => None,
        };
        if e.is_some() {
            self.last = e;
        }
        e
    }

    /// The connector (index) whose footprint on floor `floor` holds `p`, if any.
    fn connector_at(&self, floor: usize, p: Vec2) -> Option<usize> {
        let ordinal = self.venue.floors[floor].info.ordinal;
        self.venue.connectors.iter().position(|c| c.on(ordinal).is_some_and(|poly| poly.contains(p)))
    }

    /// After the likeliest floor `b`'s estimate `e`: entering a connector opens the floors it
    /// joins (a tracker each, started where the connector stands there, at
    /// [`PhoneConfig::floor_change_probability`]); leaving it ends the transit.
    fn follow_connectors(&mut self, b: usize, e: PositionEstimate) {
        if self.venue.connectors.is_empty() {
            return;
        }
        let p = Vec2::new(e.x_m, e.y_m);
        let here = self.connector_at(b, p);
        match (here, self.transit) {
            (Some(c), None) => {
                self.transit = Some(Transit { connector: c, from: b, p_ref_hpa: self.pressure.map(|x| x.1) });
                let conn = &self.venue.connectors[c];
                let lp_b = self.tracks[b].as_ref().map_or(0.0, |t| t.log_p);
                let open: Vec<(usize, Vec2)> = conn
                    .footprints
                    .iter()
                    .filter_map(|fp| {
                        let i = self.venue.floor_index(fp.ordinal)?;
                        if self.tracks[i].is_some() {
                            return None;
                        }
                        // Where the walker would be there: the same place, else the middle of
                        // the connector's footprint.
                        let q = self
                            .venue
                            .transfer(b, i, p)
                            .filter(|q| fp.polygon.contains(*q))
                            .unwrap_or_else(|| polygon_centre(&fp.polygon));
                        Some((i, q))
                    })
                    .collect();
                let prior = libm::log(self.cfg.floor_change_probability.clamp(1e-6, 0.5));
                for (i, q) in open {
                    let mut t = self.track(i, lp_b + prior);
                    t.loc.set_position(e.t_ns, q, e.accuracy_m.max(1.0));
                    self.tracks[i] = Some(t);
                }
                self.normalise_floors();
            }
            (None, Some(_)) if self.leaving(b, p) => {
                // The barometer's terms stay in the floors' weights: the height it measured
                // is the floor's.
                self.tracks.iter_mut().flatten().for_each(|t| t.baro_ll = 0.0);
                self.transit = None;
                self.normalise_floors();
            }
            _ => {}
        }
    }

    /// Whether the walker at `p` on floor `b` has left the transit's connector (by more
    /// than its cluster radius, so that a cloud at the footprint's edge does not flicker).
    fn leaving(&self, b: usize, p: Vec2) -> bool {
        let Some(t) = self.transit else { return false };
        let ordinal = self.venue.floors[b].info.ordinal;
        let Some(poly) = self.venue.connectors[t.connector].on(ordinal) else { return true };
        let r = self.cfg.cluster_radius_m;
        !poly.contains(p) && poly.edges().all(|s| s.distance_to(p) > r)
    }

    /// A barometer sample: smoothed, and during a transit the floors weighed by the height
    /// change since the connector was entered against their elevations.
    fn pressure_sample(&mut self, t: TimeNs, hpa: f64) {
        let smoothed = match self.pressure {
            Some((t0, p0)) if t > t0 => {
                let a = 1.0 - libm::exp(-((t - t0) as f64 * 1e-9) / PRESSURE_TAU_S);
                p0 + a * (hpa - p0)
            }
            Some((_, p0)) => p0,
            None => hpa,
        };
        self.pressure = Some((t, smoothed));
        let Some(tr) = &mut self.transit else { return };
        let p_ref = *tr.p_ref_hpa.get_or_insert(smoothed);
        let from = tr.from;
        let rise_m = (p_ref - smoothed) * METRES_PER_HPA;
        let sigma = self.cfg.baro_sigma_m.max(0.05);
        let z_from = self.elevation(from);
        for i in 0..self.tracks.len() {
            let z = self.elevation(i);
            if let Some(t) = &mut self.tracks[i] {
                let r = (rise_m - (z - z_from)) / sigma;
                let ll = -0.5 * r * r;
                t.log_p += ll - t.baro_ll;
                t.baro_ll = ll;
            }
        }
        self.normalise_floors();
    }

    /// Floor `i`'s elevation (m): the venue's, else its ordinal times
    /// [`PhoneConfig::storey_height_m`].
    fn elevation(&self, i: usize) -> f64 {
        let info = &self.venue.floors[i].info;
        info.elevation_m.unwrap_or(info.ordinal as f64 * self.cfg.storey_height_m)
    }

    /// A scan's floor evidence on every floor in question; drops the floors it rules out.
    fn weigh_floors(&mut self, scan: &WifiScan) {
        // The gate sees every scan, one floor in question or several: a floor a connector
        // opens later is weighed with the freshness and throttle of the scans before it.
        let Some(fresh_since) = self.gate.accept(scan, self.last_imu_t, &self.cfg, &mut self.gate_stats)
        else {
            return;
        };
        let heard: Vec<(Bssid, f64)> =
            fresh_entries(scan, fresh_since).map(|e| (e.bssid, e.rssi_dbm as f64)).collect();
        if heard.is_empty() {
            return;
        }
        self.gate.mark_used(scan.t_ns, &self.cfg);
        if self.tracks.iter().flatten().count() < 2 {
            return;
        }
        let temper = self.cfg.floor_temper * scan_temper(heard.len(), self.rho) * self.gate.time_weight();
        // Where the walker is, whatever the floor: every floor's cloud in proportion to the
        // floor's probability (a floor cannot move its own cloud to where its maps suit the
        // scan best), each point then taken to every floor at its longitude and latitude.
        // Floors without a cloud yet (a global start's first scan) are averaged over their
        // plan instead.
        let mut shared: Vec<(usize, Vec2)> = Vec::new();
        for (i, tr) in self.tracks.iter().enumerate() {
            let Some(tr) = tr else { continue };
            let (ps, ws) = tr.loc.cloud();
            let k = libm::round(EVIDENCE_POINTS as f64 * libm::exp(tr.log_p)) as usize;
            if !ps.is_empty() && k > 0 {
                shared.extend(weighted_points(ps, ws, k).into_iter().map(|p| (i, p)));
            }
        }
        let clouds = self.tracks.iter().flatten().all(|t| !t.loc.particles().is_empty());
        let mut evidence: Vec<(usize, f64)> = Vec::new();
        for i in (0..self.tracks.len()).filter(|&i| self.tracks[i].is_some()) {
            let f = &self.venue.floors[i];
            let points: Vec<Vec2> = if clouds && !shared.is_empty() {
                shared.iter().filter_map(|&(from, p)| self.venue.transfer(from, i, p)).collect()
            } else {
                f.lattice.clone()
            };
            evidence.push((i, floor_scan_loglik(&f.maps, &heard, &points, &self.cfg)));
        }
        // A scan no floor explains at all (or a degenerate map's NaN) tells nothing.
        if evidence.iter().any(|e| e.1.is_nan()) || evidence.iter().all(|e| e.1 == f64::NEG_INFINITY) {
            return;
        }
        for (i, ll) in evidence {
            if let Some(tr) = &mut self.tracks[i] {
                tr.log_p += temper * ll;
            }
        }
        self.normalise_floors();
    }

    fn normalise_floors(&mut self) {
        let lps: Vec<f64> = self.tracks.iter().flatten().map(|t| t.log_p).collect();
        let m = lps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !m.is_finite() {
            // No floor keeps any weight: every floor in question equally likely again.
            let n = lps.len().max(1) as f64;
            self.tracks.iter_mut().flatten().for_each(|t| t.log_p = -libm::log(n));
            return;
        }
        let lse = m + libm::log(lps.iter().map(|l| libm::exp(l - m)).sum::<f64>());
        let drop = libm::log(self.cfg.floor_drop_probability.clamp(0.0, 0.5));
        // The floors of a connector being walked stay in question until it is left.
        let joined: Vec<usize> = self
            .transit
            .map(|t| {
                self.venue.connectors[t.connector]
                    .ordinals()
                    .filter_map(|o| self.venue.floor_index(o))
                    .collect()
            })
            .unwrap_or_default();
        for (i, t) in self.tracks.iter_mut().enumerate() {
            if let Some(tr) = t {
                tr.log_p -= lse;
                // (The likeliest floor, at log-probability 0 before normalising, stays.)
                if tr.log_p < drop && tr.log_p + lse < m && !joined.contains(&i) {
                    *t = None;
                }
            }
        }
        // Renormalise over the floors kept.
        let lps: Vec<f64> = self.tracks.iter().flatten().map(|t| t.log_p).collect();
        let m = lps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = m + libm::log(lps.iter().map(|l| libm::exp(l - m)).sum::<f64>());
        self.tracks.iter_mut().flatten().for_each(|t| t.log_p -= lse);
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;
    use crate::event::PressureSample;
    use crate::venue::{ConnectorKind, Footprint};

    /// Two floors of the office (no signal maps), 3.5 m apart, stairs of 4 m × 4 m around
    /// (20, 11.5) when `stairs`.
    fn two_floors(stairs: bool) -> Arc<VenueMaps> {
        let maps =
            Arc::new(PhoneMaps::new(crate::sim::office::office_plan(), Default::default(), None, None));
        let floor = |ordinal: i32| {
            let info = FloorInfo {
                ordinal,
                name: alloc::format!("F{ordinal}"),
                elevation_m: Some(3.5 * ordinal as f64),
                georeference: None,
            };
            (info, Arc::clone(&maps), StepModel::DEFAULT)
        };
        let square = crate::geometry::Polygon {
            exterior: alloc::vec![
                Vec2::new(18.0, 9.5),
                Vec2::new(22.0, 9.5),
                Vec2::new(22.0, 13.5),
                Vec2::new(18.0, 13.5)
            ],
            holes: Vec::new(),
        };
        let connectors = if stairs {
            alloc::vec![Connector {
                id: "stairs".into(),
                kind: ConnectorKind::Stairs,
                footprints: alloc::vec![
                    Footprint { ordinal: 0, polygon: square.clone() },
                    Footprint { ordinal: 1, polygon: square },
                ],
            }]
        } else {
            Vec::new()
        };
        Arc::new(VenueMaps::new("office".into(), 1, alloc::vec![floor(0), floor(1)], connectors))
    }

    /// Standing at (x, y) on the ground floor, 10 Hz pressure: `hpa(t_s)` for 30 s. The
    /// likeliest floor's ordinal after each second.
    fn ride(venue: Arc<VenueMaps>, x: f64, hpa: impl Fn(f64) -> f64) -> Vec<Option<i32>> {
        ride_on(venue, x, hpa).0
    }

    fn ride_on(
        venue: Arc<VenueMaps>,
        x: f64,
        hpa: impl Fn(f64) -> f64,
    ) -> (Vec<Option<i32>>, VenueLocalizer) {
        let mut loc = VenueLocalizer::new(Arc::clone(&venue), PhoneConfig::default());
        loc.set_position(0, 0, Vec2::new(x, 11.5), 0.3, true);
        let mut floors = Vec::new();
        for k in 1..=300 {
            let t = k as i64 * 100_000_000;
            loc.push(&SensorEvent::Pressure(PressureSample { t_ns: t, hpa: hpa(k as f64 * 0.1) as f32 }));
            if k % 10 == 0 {
                floors.push(loc.floor().map(|i| venue.floors[i].info.ordinal));
            }
        }
        (floors, loc)
    }

    /// The pressure of climbing one storey (3.5 m) from 5 s to 15 s, on a drifting weather
    /// reference (+0.5 hPa per hour) and a phone offset of −2 hPa.
    fn climb(t: f64) -> f64 {
        let rise = 3.5 * ((t - 5.0) / 10.0).clamp(0.0, 1.0);
        1011.0 + 0.5 * t / 3600.0 - rise / METRES_PER_HPA
    }

    #[test]
    fn a_climb_in_the_stairs_changes_the_floor() {
        let (floors, mut loc) = ride_on(two_floors(true), 20.0, climb);
        // Up the storey (from 15 s) the first floor; both in question while in the stairs.
        assert!(floors[..5].iter().all(|f| *f == Some(0)), "{floors:?}");
        assert!(floors[16..].iter().all(|f| *f == Some(1)), "{floors:?}");
        assert_eq!(loc.floor_probabilities().len(), 2);
        // Walking out of the stairs ends the transit; the climb's evidence stays.
        for k in 0..12 {
            loc.apply_step(30_000_000_000 + k * 500_000_000, 0.7, 0.0).unwrap();
        }
        let t = 37_000_000_000;
        loc.push(&SensorEvent::Pressure(PressureSample { t_ns: t, hpa: climb(37.0) as f32 }));
        assert!(loc.transit.is_none(), "still in the stairs at {:?}", loc.estimate());
        let p = loc.floor_probabilities();
        assert!(p.iter().any(|&(i, p)| i == 1 && p > 0.9), "{p:?}");
        assert_eq!(loc.estimate().and_then(|e| e.floor), Some(1));
    }

    #[test]
    fn no_floor_changes_without_a_climb_a_connector_or_inside_one() {
        // Standing in the stairs with the pressure still: the ground floor stays.
        let still = ride(two_floors(true), 20.0, |t| 1011.0 + 0.5 * t / 3600.0);
        assert!(still.iter().all(|f| *f == Some(0)), "{still:?}");
        // The same climb away from the stairs (a lift the map does not know, or the weather):
        // no connector, no new floor.
        let away = ride(two_floors(true), 5.0, climb);
        assert!(away.iter().all(|f| *f == Some(0)), "{away:?}");
        let none = ride(two_floors(false), 20.0, climb);
        assert!(none.iter().all(|f| *f == Some(0)), "{none:?}");
    }
}
