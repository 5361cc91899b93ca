//! Time-of-day lighting: a sun that moves within an episode and changes between episodes.

use crate::scenario::LightingConfig;
use rand::Rng;
use std::f64::consts::PI;

/// Per-episode draw from the scenario's lighting ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightingDraw {
    pub start_hour: f64,
    pub sun_intensity: f64,
    pub ambient: f64,
}

impl LightingDraw {
    pub fn sample(cfg: &LightingConfig, rng: &mut impl Rng) -> LightingDraw {
        LightingDraw {
            start_hour: cfg.start_hour.lerp(rng.random()),
            sun_intensity: cfg.sun_intensity.lerp(rng.random()),
            ambient: cfg.ambient.lerp(rng.random()),
        }
    }
}

/// The light of one frame, in the renderer's y-up world; colours are linear RGB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    pub hour: f64,
    /// Unit vector towards the sun.
    pub sun_dir: [f32; 3],
    /// Sun colour times intensity.
    pub sun: [f32; 3],
    pub ambient: [f32; 3],
    pub sky_zenith: [f32; 3],
    pub sky_horizon: [f32; 3],
    /// Strength of the car's headlights (0 = off).
    pub headlights: f32,
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * t)
}

fn f32x3(v: [f64; 3], scale: f64) -> [f32; 3] {
    v.map(|c| (c * scale) as f32)
}

/// Sun position and colours at an hour of the day. The sun rises in the east (+x) at 6 h,
/// stands in the south (−y) at noon at `noon_elevation_deg`, and sets in the west at 18 h.
pub fn light_at(cfg: &LightingConfig, draw: &LightingDraw, hour: f64) -> Light {
    let day_phase = (hour - 6.0) / 12.0;
    let elevation = cfg.noon_elevation_deg.to_radians() * (PI * day_phase).sin();
    let azimuth = PI * day_phase;
    // Planar (east, north) = (cos az, −sin az); render world maps planar y to −z.
    let (ce, se) = (elevation.cos(), elevation.sin());
    let sun_dir = [ce * azimuth.cos(), se, ce * azimuth.sin()];
    let elevation_deg = elevation.to_degrees();
    let daylight = smoothstep(-4.0, 8.0, elevation_deg);
    let high = smoothstep(2.0, 35.0, elevation_deg);
    let sun_colour = mix([1.0, 0.55, 0.30], [1.0, 0.97, 0.92], high);
    let sun_strength = draw.sun_intensity * daylight * (0.35 + 0.65 * high);
    let zenith = mix([0.30, 0.32, 0.55], [0.30, 0.52, 0.86], high);
    let horizon = mix([0.92, 0.62, 0.42], [0.74, 0.82, 0.92], high);
    let sky_level = 0.15 + 0.85 * daylight;
    let ambient_level = draw.ambient * (0.3 + 0.7 * daylight);
    let light = Light {
        hour,
        sun_dir: f32x3(sun_dir, 1.0),
        sun: f32x3(sun_colour, sun_strength),
        ambient: f32x3(mix([0.8, 0.8, 0.95], zenith, 0.3), ambient_level),
        sky_zenith: f32x3(zenith, sky_level),
        sky_horizon: f32x3(horizon, sky_level),
        headlights: cfg.headlights as f32,
    };
    if cfg.cloud_cover > 0.0 {
        overcast(light, cfg.cloud_cover, daylight)
    } else {
        light
    }
}

/// Cloud hides the sun and spreads its light: the direct beam fades, the diffuse light
/// grows a little, and the sky turns a flat grey.
fn overcast(mut light: Light, cover: f64, daylight: f64) -> Light {
    let c = cover as f32;
    light.sun = light.sun.map(|x| x * (1.0 - 0.85 * c));
    let grey = (0.55 * (0.15 + 0.85 * daylight)) as f32;
    let to_grey = |v: [f32; 3]| v.map(|x| x + (grey - x) * c);
    light.sky_zenith = to_grey(light.sky_zenith);
    light.sky_horizon = to_grey(light.sky_horizon);
    light.ambient = light.ambient.map(|x| x * (1.0 + 0.6 * c));
    light
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn draw() -> LightingDraw {
        LightingDraw {
            start_hour: 12.0,
            sun_intensity: 1.0,
            ambient: 0.35,
        }
    }

    #[test]
    fn noon_sun_stands_south_at_its_elevation() {
        let cfg = Scenario::ring().lighting;
        let l = light_at(&cfg, &draw(), 12.0);
        let elevation = (l.sun_dir[1] as f64).asin().to_degrees();
        assert!((elevation - cfg.noon_elevation_deg).abs() < 1e-3);
        // South is planar −y, i.e. render +z.
        assert!(l.sun_dir[2] > 0.4 && l.sun_dir[0].abs() < 1e-5);
    }

    #[test]
    fn cloud_dims_the_sun_and_greys_the_sky() {
        let mut cfg = Scenario::ring().lighting;
        let clear = light_at(&cfg, &draw(), 12.0);
        cfg.cloud_cover = 1.0;
        let cloudy = light_at(&cfg, &draw(), 12.0);
        let sum = |c: [f32; 3]| c.iter().sum::<f32>();
        assert!(sum(cloudy.sun) < 0.2 * sum(clear.sun));
        assert!(sum(cloudy.ambient) > sum(clear.ambient));
        let spread = |c: [f32; 3]| c[2] - c[0];
        assert!(
            spread(cloudy.sky_zenith).abs() < 0.01,
            "{:?}",
            cloudy.sky_zenith
        );
    }

    #[test]
    fn night_has_no_sun_and_little_ambient() {
        let cfg = Scenario::ring().lighting;
        let night = light_at(&cfg, &draw(), 22.0);
        assert_eq!(night.sun, [0.0; 3]);
        assert!(
            night.ambient.iter().all(|&x| x < 0.15),
            "{:?}",
            night.ambient
        );
    }

    #[test]
    fn dawn_is_dimmer_and_warmer_than_noon() {
        let cfg = Scenario::ring().lighting;
        let dawn = light_at(&cfg, &draw(), 6.5);
        let noon = light_at(&cfg, &draw(), 12.0);
        let sum = |c: [f32; 3]| c.iter().sum::<f32>();
        assert!(sum(dawn.sun) < 0.6 * sum(noon.sun));
        assert!(dawn.sun[2] / dawn.sun[0] < noon.sun[2] / noon.sun[0]);
        assert!(sum(dawn.sky_zenith) < sum(noon.sky_zenith));
    }
}
