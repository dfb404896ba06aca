//! Local ENU metres ↔ geodetic WGS-84 around the home position, with the local-tangent-plane
//! (flat-earth) approximation — good to centimetres over the few hundred metres a mission covers.

use serde::{Deserialize, Serialize};

/// WGS-84 semi-major axis, m.
const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 first eccentricity squared.
const WGS84_E2: f64 = 6.694_379_990_14e-3;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Home {
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Altitude above mean sea level, m.
    pub altitude_m: f64,
}

impl Default for Home {
    /// The University of Minnesota's UMore Park, where the authors flew (approximately).
    fn default() -> Self {
        Home { latitude_deg: 44.7275, longitude_deg: -93.0975, altitude_m: 290.0 }
    }
}

impl Home {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.latitude_deg.abs() <= 89.0) || !(self.longitude_deg.abs() <= 180.0) || !self.altitude_m.is_finite() {
            return Err(format!(
                "home: latitude must be within ±89°, longitude within ±180° and altitude finite, got ({}, {}, {})",
                self.latitude_deg, self.longitude_deg, self.altitude_m
            ));
        }
        Ok(())
    }

    /// Metres per radian of latitude and of longitude at home.
    fn radii(&self) -> (f64, f64) {
        let phi = self.latitude_deg.to_radians();
        let s = phi.sin();
        let d = 1.0 - WGS84_E2 * s * s;
        let meridian = WGS84_A * (1.0 - WGS84_E2) / d.powf(1.5);
        let normal = WGS84_A / d.sqrt();
        (meridian, normal * phi.cos())
    }

    /// (latitude °, longitude °, altitude AMSL m) of a local ENU point.
    pub fn to_geodetic(&self, enu: [f64; 3]) -> (f64, f64, f64) {
        let (rn, re) = self.radii();
        (self.latitude_deg + (enu[1] / rn).to_degrees(), self.longitude_deg + (enu[0] / re).to_degrees(), self.altitude_m + enu[2])
    }

    /// Local ENU of a geodetic point.
    pub fn to_enu(&self, lat_deg: f64, lon_deg: f64, alt_m: f64) -> [f64; 3] {
        let (rn, re) = self.radii();
        [(lon_deg - self.longitude_deg).to_radians() * re, (lat_deg - self.latitude_deg).to_radians() * rn, alt_m - self.altitude_m]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scale() {
        let h = Home::default();
        let p = [120.0, -75.0, 12.0];
        let (lat, lon, alt) = h.to_geodetic(p);
        let q = h.to_enu(lat, lon, alt);
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 1e-9);
        }
        // one arc-minute of latitude is about one nautical mile (1852 m) at mid latitudes
        let north = h.to_enu(h.latitude_deg + 1.0 / 60.0, h.longitude_deg, h.altitude_m)[1];
        assert!((north - 1852.0).abs() < 5.0, "{north}");
    }
}
