//! The scene file as written (serde form, before validation). See `docs/scenes.md`.

use serde::Deserialize;

/// A 3x4 affine matrix: three rows, the last column is the translation.
pub type Affine = [[f64; 4]; 3];

pub const IDENTITY: Affine = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
];

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    pub camera: RawCamera,
    #[serde(default)]
    pub materials: Vec<RawMaterial>,
    #[serde(default)]
    pub geometry: Vec<RawGeometry>,
    #[serde(default)]
    pub lights: Vec<RawLight>,
    #[serde(default)]
    pub run: RawRun,
}

fn up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}
fn fov() -> f64 {
    40.0
}
fn image() -> u32 {
    256
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawCamera {
    pub position: [f64; 3],
    pub look_at: [f64; 3],
    #[serde(default = "up")]
    pub up: [f64; 3],
    #[serde(default = "fov")]
    pub fov: f64,
    #[serde(default = "image")]
    pub width: u32,
    #[serde(default = "image")]
    pub height: u32,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MaterialType {
    Lambertian,
    Mirror,
    Dielectric,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawMaterial {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: MaterialType,
    pub reflectance: Option<[f64; 3]>,
    pub ior: Option<f64>,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum GeometryType {
    Quad,
    Box,
    Sphere,
    Mesh,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawGeometry {
    #[serde(rename = "type")]
    pub kind: GeometryType,
    pub name: Option<String>,
    pub material: String,
    pub corners: Option<[[f64; 3]; 4]>,
    pub transform: Option<Affine>,
    #[serde(alias = "center")]
    pub centre: Option<[f64; 3]>,
    pub radius: Option<f64>,
    pub path: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawLight {
    pub name: Option<String>,
    pub corners: [[f64; 3]; 4],
    pub radiance: [f64; 3],
    pub normal: Option<[f64; 3]>,
    pub material: Option<String>,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum RawFilter {
    #[default]
    Box,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
pub struct RawRun {
    pub global_photons: u64,
    pub caustic_photons: u64,
    pub k: u32,
    pub max_radius: f64,
    pub tile_size: [u32; 2],
    pub shadow_rays: u32,
    pub final_gather_rays: u32,
    pub c_j_theta: u32,
    pub c_j_phi: u32,
    pub photon_seed: u64,
    pub render_seed: u64,
    pub pixel_samples: u32,
    pub eye_samples: u32,
    pub shadow_strata: bool,
    pub filter: RawFilter,
    pub irradiance_cache: bool,
    pub ic_scope: RawIcScope,
    pub eps_max: f64,
    pub importance_sampling: bool,
    pub is_floor: f64,
    pub reorder: RawReorder,
    pub direction_bins: u32,
    pub density_estimate: RawDensityEstimate,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RawDensityEstimate {
    #[default]
    #[serde(rename = "k")]
    K,
    #[serde(rename = "k_minus_1")]
    KMinus1,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum RawIcScope {
    #[default]
    Tile,
    Neighbours,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum RawReorder {
    None,
    #[default]
    Binned,
}

impl Default for RawRun {
    fn default() -> Self {
        let hw = crate::params::Params::HARDWARE;
        Self {
            global_photons: 200_000,
            caustic_photons: 50_000,
            k: 50,
            max_radius: 0.1,
            tile_size: [crate::params::TILE_W as u32, crate::params::TILE_H as u32],
            shadow_rays: 1,
            final_gather_rays: 64,
            c_j_theta: hw.c_j_theta as u32,
            c_j_phi: hw.c_j_phi as u32,
            photon_seed: 1,
            render_seed: 2,
            pixel_samples: 1,
            eye_samples: 1,
            shadow_strata: false,
            filter: RawFilter::Box,
            irradiance_cache: true,
            ic_scope: RawIcScope::Tile,
            eps_max: 0.05,
            importance_sampling: true,
            is_floor: 0.1,
            reorder: RawReorder::Binned,
            direction_bins: 8,
            density_estimate: RawDensityEstimate::K,
        }
    }
}
