//! The raster model of a scene as the contract defines it (SCENE_FORMAT.md, "The raster
//! model, exactly") and as each classic shader mistake would make it.
//!
//! The first hit of every pixel-centre ray is found once (a G-buffer, [`GBuffer`]); every
//! hypothesis then shades it, as a deferred renderer would, with its [`Mistakes`]. With no
//! mistake the result is the raster integrator's image at one sample per pixel (a test
//! holds the two together). The mistakes, by the names `diagnose --json` prints:
//!
//! | name | what the shader does instead of the contract |
//! |---|---|
//! | `view_depth_fog` | the fog's distance is the view-space depth (along the camera's axis), not the distance from the eye |
//! | `fog_factor_reversed` | f and 1 - f swapped: C_shaded (1 - f) + C_fog f |
//! | `gamma_twice` | the display encoding applied twice |
//! | `no_gamma` | no display encoding: linear values written to the 8-bit framebuffer |
//! | `srgb_for_gamma` | the sRGB curve where the power law was meant (the power 2.2 where sRGB was meant) |
//! | `light_vector_reversed` | the light vector points from the light to the surface (n.l and the BRDF; the spot cone keeps the true one) |
//! | `no_inverse_square` | no 1/r^2: E = I cos |
//! | `spot_linear` | the spot falloff t instead of t^2 |
//! | `spot_cone_wrong_vector` | the cone test on the view vector (eye to surface) instead of the light-to-surface vector |
//! | `line_unclamped` | the line light's closest point with t not clamped to [0, 1]: an infinite line |
//! | `line_midpoint` | the segment's midpoint in place of its closest point |
//! | `quilez_amount` | Quilez's fog amount min(tau, 1) as the fog weight where 1 - exp(-tau) was meant |
//! | `height_fog_sign` | the height fog's density exp(+b (y - h0)): the falloff's sign flipped |
//! | `height_fog_base` | the height fog's base height at the eye (positions in view space) instead of `base_height` |
//! | `normals_not_renormalised` | the interpolated vertex normal used without normalising it (only meshes with vertex normals) |
//! | `no_ambient` | the ambient term albedo * environment radiance missing |
//!
//! The line-light mistakes concern the closest-point model (`line_light = "closest_point"`,
//! the default); with `"analytic"` only `no_ambient`, the fog and the gamma mistakes apply.
//! The fog between a light and the surface (`light_attenuation`) is always the contract's.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::analytic::light::{
    clip_segment_above_plane, closest_point_on_segment, segment_irradiance_unclipped,
};
use crate::image::png::Encoding;
use crate::integrator::SurfacePoint;
use crate::integrator::raster::{Fog, FogModel, RasterSettings, brdf};
use crate::light::{Light, range_window};
use crate::scene::Scene;
use crate::scene::desc::{CameraDesc, RasterLineLight};

/// One classic shader mistake (the module table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Mistake {
    ViewDepthFog,
    FogFactorReversed,
    GammaTwice,
    NoGamma,
    SrgbForGamma,
    LightVectorReversed,
    NoInverseSquare,
    SpotLinear,
    SpotConeWrongVector,
    LineUnclamped,
    LineMidpoint,
    QuilezAmount,
    HeightFogSign,
    HeightFogBase,
    NormalsNotRenormalised,
    NoAmbient,
}

impl Mistake {
    /// Every mistake, in the order of the module table.
    pub const ALL: [Mistake; 16] = [
        Mistake::ViewDepthFog,
        Mistake::FogFactorReversed,
        Mistake::GammaTwice,
        Mistake::NoGamma,
        Mistake::SrgbForGamma,
        Mistake::LightVectorReversed,
        Mistake::NoInverseSquare,
        Mistake::SpotLinear,
        Mistake::SpotConeWrongVector,
        Mistake::LineUnclamped,
        Mistake::LineMidpoint,
        Mistake::QuilezAmount,
        Mistake::HeightFogSign,
        Mistake::HeightFogBase,
        Mistake::NormalsNotRenormalised,
        Mistake::NoAmbient,
    ];

    /// The name `diagnose --json` prints (a contract for scripts).
    pub fn name(self) -> &'static str {
        match self {
            Mistake::ViewDepthFog => "view_depth_fog",
            Mistake::FogFactorReversed => "fog_factor_reversed",
            Mistake::GammaTwice => "gamma_twice",
            Mistake::NoGamma => "no_gamma",
            Mistake::SrgbForGamma => "srgb_for_gamma",
            Mistake::LightVectorReversed => "light_vector_reversed",
            Mistake::NoInverseSquare => "no_inverse_square",
            Mistake::SpotLinear => "spot_linear",
            Mistake::SpotConeWrongVector => "spot_cone_wrong_vector",
            Mistake::LineUnclamped => "line_unclamped",
            Mistake::LineMidpoint => "line_midpoint",
            Mistake::QuilezAmount => "quilez_amount",
            Mistake::HeightFogSign => "height_fog_sign",
            Mistake::HeightFogBase => "height_fog_base",
            Mistake::NormalsNotRenormalised => "normals_not_renormalised",
            Mistake::NoAmbient => "no_ambient",
        }
    }

    /// The mistake of a name (None for an unknown name).
    pub fn from_name(name: &str) -> Option<Mistake> {
        Mistake::ALL.into_iter().find(|m| m.name() == name)
    }

    /// What the shader does, one phrase for the report.
    pub fn what(self) -> &'static str {
        match self {
            Mistake::ViewDepthFog => {
                "fog computed on the view-space depth instead of the distance from the eye"
            }
            Mistake::FogFactorReversed => {
                "the fog factor reversed: f and 1 - f swapped in the blend"
            }
            Mistake::GammaTwice => "the display gamma applied twice",
            Mistake::NoGamma => "no display gamma: linear values written to the framebuffer",
            Mistake::SrgbForGamma => {
                "the sRGB curve where the power-law gamma was meant (or the reverse)"
            }
            Mistake::LightVectorReversed => "the light vector reversed (surface minus light)",
            Mistake::NoInverseSquare => "no inverse-square falloff of the lights",
            Mistake::SpotLinear => "the spot falloff linear (t) instead of t^2",
            Mistake::SpotConeWrongVector => {
                "the spot cone tested against the view vector instead of the light vector"
            }
            Mistake::LineUnclamped => {
                "the line light's closest point not clamped to the segment (an infinite line)"
            }
            Mistake::LineMidpoint => "the line light's midpoint used in place of its closest point",
            Mistake::QuilezAmount => {
                "Quilez's fog amount min(tau, 1) used where 1 - exp(-tau) was meant"
            }
            Mistake::HeightFogSign => "the height fog's falloff sign flipped (denser upwards)",
            Mistake::HeightFogBase => {
                "the height fog's base height taken at the eye (view-space positions)"
            }
            Mistake::NormalsNotRenormalised => "interpolated normals not renormalised",
            Mistake::NoAmbient => "the ambient term missing",
        }
    }

    /// Where in the image its evidence usually lies, for the report.
    pub fn where_(self) -> &'static str {
        match self {
            Mistake::ViewDepthFog => "the fog towards the image's sides and corners",
            Mistake::FogFactorReversed
            | Mistake::QuilezAmount
            | Mistake::HeightFogSign
            | Mistake::HeightFogBase => "the fog, most in its far field",
            Mistake::GammaTwice | Mistake::NoGamma | Mistake::SrgbForGamma => {
                "every pixel, most in the mid-tones and shadows"
            }
            Mistake::LightVectorReversed | Mistake::NoInverseSquare => "the lit surfaces",
            Mistake::SpotLinear | Mistake::SpotConeWrongVector => "the spot cone",
            Mistake::LineUnclamped | Mistake::LineMidpoint => {
                "the surfaces and fog near the line light, beyond its ends"
            }
            Mistake::NormalsNotRenormalised => "curved meshes between their vertices",
            Mistake::NoAmbient => "the surfaces in shadow or facing away from the lights",
        }
    }

    /// Mistakes of one group exclude each other (one display encoding, one line point).
    fn group(self) -> Option<u8> {
        match self {
            Mistake::GammaTwice | Mistake::NoGamma | Mistake::SrgbForGamma => Some(0),
            Mistake::LineUnclamped | Mistake::LineMidpoint => Some(1),
            _ => None,
        }
    }

    fn bit(self) -> u32 {
        1 << (self as u32)
    }

    fn is_display(self) -> bool {
        self.group() == Some(0)
    }
}

/// A set of mistakes: the clean model (empty), one mistake or a combination.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Mistakes(u32);

impl Mistakes {
    /// The contract's model.
    pub const CLEAN: Mistakes = Mistakes(0);

    pub fn one(m: Mistake) -> Mistakes {
        Mistakes(m.bit())
    }

    /// The pair, or None when the two exclude each other (or are the same).
    pub fn pair(a: Mistake, b: Mistake) -> Option<Mistakes> {
        if a == b || (a.group().is_some() && a.group() == b.group()) {
            return None;
        }
        Some(Mistakes(a.bit() | b.bit()))
    }

    pub fn has(self, m: Mistake) -> bool {
        self.0 & m.bit() != 0
    }

    pub fn is_clean(self) -> bool {
        self.0 == 0
    }

    /// The mistakes in the set, in table order.
    pub fn list(self) -> Vec<Mistake> {
        Mistake::ALL.into_iter().filter(|m| self.has(*m)).collect()
    }

    /// `clean`, a mistake's name, or two names joined by `+`.
    pub fn name(self) -> String {
        if self.is_clean() {
            return "clean".into();
        }
        let names: Vec<&str> = self.list().into_iter().map(Mistake::name).collect();
        names.join("+")
    }

    /// The set of a name as [`Mistakes::name`] writes it.
    pub fn from_name(name: &str) -> Option<Mistakes> {
        if name == "clean" {
            return Some(Mistakes::CLEAN);
        }
        let mut set = Mistakes::CLEAN;
        for part in name.split('+') {
            set.0 |= Mistake::from_name(part)?.bit();
        }
        Some(set)
    }

    /// The same set without its display mistakes: what the linear image depends on.
    pub fn linear_part(self) -> Mistakes {
        Mistakes(
            self.list()
                .into_iter()
                .filter(|m| !m.is_display())
                .fold(0, |acc, m| acc | m.bit()),
        )
    }
}

/// The first hit of one pixel-centre ray.
#[derive(Clone, Copy, Debug)]
struct GPixel {
    /// Unit ray direction.
    d: Vec3,
    /// The hit, and the length of the interpolated vertex normal before normalising (1
    /// without vertex normals).
    hit: Option<(SurfacePoint, f32)>,
}

/// The first hits of the pixel-centre rays of a scene at width x height: what every
/// hypothesis shades.
pub struct GBuffer {
    pub width: usize,
    pub height: usize,
    eye: Vec3,
    /// The camera's viewing axis (unit), for view-space depth.
    forward: DVec3,
    pixels: Vec<GPixel>,
}

impl GBuffer {
    /// Traces the pixel-centre ray of every pixel (one sample per pixel, as a rasterizer
    /// without MSAA samples). The scene's camera must be made for this size.
    pub fn trace(scene: &Scene) -> GBuffer {
        let (w, h) = (scene.render.width, scene.render.height);
        let eye = scene.camera.eye();
        let forward = match &scene.camera_desc {
            CameraDesc::LookAt { eye, target, .. } => (*target - *eye).normalize(),
            CameraDesc::Matrices { view, .. } => {
                view.inverse().transform_vector3(-DVec3::Z).normalize()
            }
        };
        let pixels = (0..(w as usize * h as usize))
            .into_par_iter()
            .map(|i| {
                let (x, y) = (i % w as usize, i / w as usize);
                let ray = scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5, w, h);
                let hit = SurfacePoint::find(scene, &ray, f32::INFINITY).map(|sp| {
                    let len = scene
                        .accel
                        .closest(ray.o, ray.d, f32::INFINITY)
                        .map_or(1.0, |hit| {
                            raw_normal_length(scene, hit.prim, hit.b1, hit.b2)
                        });
                    (sp, len)
                });
                GPixel { d: ray.d, hit }
            })
            .collect();
        GBuffer {
            width: w as usize,
            height: h as usize,
            eye: eye.as_vec3(),
            forward,
            pixels,
        }
    }

    /// The linear image of the model with these mistakes (display mistakes are ignored
    /// here: see [`display`]).
    pub fn shade(&self, scene: &Scene, s: &RasterSettings, m: Mistakes) -> Vec<[f32; 3]> {
        let env = scene.environment.as_dvec3();
        self.pixels
            .par_iter()
            .map(|px| {
                let c = match &px.hit {
                    None => fogged(s, m, self, env, px.d, f64::INFINITY),
                    Some((sp, len)) => {
                        let shaded = shade_point(scene, s, m, sp, *len, px.d);
                        let dist = (sp.p.as_dvec3() - self.eye.as_dvec3()).length();
                        fogged(s, m, self, shaded, px.d, dist)
                    }
                };
                c.as_vec3().to_array()
            })
            .collect()
    }
}

/// The length of the barycentric interpolation of a triangle's vertex normals (1 for a
/// sphere or a flat triangle).
fn raw_normal_length(scene: &Scene, prim: u32, b1: f32, b2: f32) -> f32 {
    let Some(tri) = scene.triangles.get(prim as usize) else {
        return 1.0;
    };
    match &tri.n {
        Some(n) => {
            let l = (n[0] * (1.0 - b1 - b2) + n[1] * b1 + n[2] * b2).length();
            if l > 0.0 { l } else { 1.0 }
        }
        None => 1.0,
    }
}

/// The display value of a linear value under the intended encoding and the mistakes:
/// encoded, clipped to [0, 1] as the 8-bit framebuffer clips (NaN shows as 0).
pub fn display(x: f32, intended: Encoding, m: Mistakes) -> f32 {
    let v = if m.has(Mistake::NoGamma) {
        x
    } else if m.has(Mistake::GammaTwice) {
        intended.encode(intended.encode(x.max(0.0)))
    } else if m.has(Mistake::SrgbForGamma) {
        let wrong = match intended {
            Encoding::Srgb => Encoding::Gamma(2.2),
            _ => Encoding::Srgb,
        };
        wrong.encode(x)
    } else {
        intended.encode(x)
    };
    if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) }
}

/// The display image of a linear one.
pub fn display_image(linear: &[[f32; 3]], intended: Encoding, m: Mistakes) -> Vec<[f32; 3]> {
    linear
        .iter()
        .map(|p| p.map(|c| display(c, intended, m)))
        .collect()
}

/// C_shaded blended with the fog over the eye's leg (d unit, len may be +inf).
fn fogged(s: &RasterSettings, m: Mistakes, g: &GBuffer, shaded: DVec3, d: Vec3, len: f64) -> DVec3 {
    let Some(clean) = &s.fog else {
        return shaded;
    };
    let mut fog: Fog = *clean;
    if let FogModel::Height { .. } = fog.model {
        if m.has(Mistake::HeightFogSign) {
            fog.falloff = -fog.falloff;
        }
        if m.has(Mistake::HeightFogBase) {
            fog.base_height = f64::from(g.eye.y);
        }
    }
    let (o, d) = (g.eye.as_dvec3(), d.as_dvec3());
    let len = if m.has(Mistake::ViewDepthFog) && len.is_finite() {
        len * d.dot(g.forward).max(0.0)
    } else {
        len
    };
    let tau = fog.optical_depth(o, d, len);
    let mut w = if m.has(Mistake::QuilezAmount) {
        tau.min(1.0)
    } else {
        fog.fog_weight(tau)
    };
    if m.has(Mistake::FogFactorReversed) {
        w = 1.0 - w;
    }
    shaded * (1.0 - w) + s.fog_color * w
}

/// One light's term at p as the (mistaken) shader computes it: the direction it uses for
/// n.l and the BRDF, the point it comes from, and E (the cosine included).
struct Incident {
    wi: Vec3,
    /// None for a light at infinity.
    from: Option<Vec3>,
    e: DVec3,
}

/// A point emitter of intensity `i` at `from`, seen from p with normal n (n unit unless
/// normals are not renormalised).
fn point_term(from: Vec3, i: DVec3, p: Vec3, n: Vec3, m: Mistakes) -> Option<Incident> {
    let v = (from - p).as_dvec3();
    let r2 = v.length_squared();
    if !(r2 > 0.0) {
        return None;
    }
    let mut wi = v / r2.sqrt();
    if m.has(Mistake::LightVectorReversed) {
        wi = -wi;
    }
    let cos = wi.dot(n.as_dvec3());
    let falloff = if m.has(Mistake::NoInverseSquare) {
        1.0
    } else {
        1.0 / r2
    };
    (cos > 0.0).then(|| Incident {
        wi: wi.as_vec3(),
        from: Some(from),
        e: i * (cos * falloff),
    })
}

/// The model's irradiance of one light at p (n the normal the shader uses, d the view ray).
fn incident(
    light: &Light,
    p: Vec3,
    n: Vec3,
    d: Vec3,
    line_light: RasterLineLight,
    m: Mistakes,
) -> Option<Incident> {
    match light {
        Light::Point(l) => {
            let window = range_window((l.position - p).length(), l.range);
            point_term(
                l.position,
                l.intensity.as_dvec3() * f64::from(window),
                p,
                n,
                m,
            )
        }
        Light::Directional(l) => {
            let mut wi = -l.direction;
            if m.has(Mistake::LightVectorReversed) {
                wi = -wi;
            }
            let cos = wi.dot(n);
            (cos > 0.0).then(|| Incident {
                wi,
                from: None,
                e: l.irradiance.as_dvec3() * f64::from(cos),
            })
        }
        Light::Spot(l) => {
            // The cone test: the light-to-surface direction, or the view vector.
            let axis_vector = if m.has(Mistake::SpotConeWrongVector) {
                d
            } else {
                (p - l.position).normalize_or_zero()
            };
            let cos_s = axis_vector.dot(l.direction);
            let t = if l.cos_inner <= l.cos_outer {
                if cos_s >= l.cos_outer { 1.0 } else { 0.0 }
            } else {
                ((cos_s - l.cos_outer) / (l.cos_inner - l.cos_outer)).clamp(0.0, 1.0)
            };
            let falloff = if m.has(Mistake::SpotLinear) { t } else { t * t }
                * range_window((l.position - p).length(), l.range);
            if falloff <= 0.0 {
                return None;
            }
            point_term(
                l.position,
                l.intensity.as_dvec3() * f64::from(falloff),
                p,
                n,
                m,
            )
        }
        Light::Line(l) => {
            let (pd, nd) = (p.as_dvec3(), n.as_dvec3());
            let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
            match line_light {
                RasterLineLight::ClosestPoint => {
                    let q = if m.has(Mistake::LineMidpoint) {
                        0.5 * (a + b)
                    } else if m.has(Mistake::LineUnclamped) {
                        closest_point_on_line(pd, a, b)
                    } else {
                        closest_point_on_segment(pd, a, b)
                    };
                    point_term(q.as_vec3(), l.intensity.as_dvec3(), p, n, m)
                }
                RasterLineLight::Analytic => {
                    let nu = nd.normalize_or_zero();
                    let (a1, b1) = clip_segment_above_plane(pd, nu, a, b)?;
                    let per_metre = l.intensity.as_dvec3() / (b - a).length();
                    let e = per_metre * segment_irradiance_unclipped(pd, nu, a1, b1);
                    let q = closest_point_on_segment(pd, a1, b1);
                    let wi = (q - pd).normalize_or_zero().as_vec3();
                    (e.max_element() > 0.0).then(|| Incident {
                        wi,
                        from: Some(q.as_vec3()),
                        e,
                    })
                }
            }
        }
    }
}

/// The point of the infinite line through a and b closest to p (a when a == b).
fn closest_point_on_line(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if !(len2 > 0.0) {
        return a;
    }
    a + ab * ((p - a).dot(ab) / len2)
}

/// C_shaded at a hit seen along d.
fn shade_point(
    scene: &Scene,
    s: &RasterSettings,
    m: Mistakes,
    sp: &SurfacePoint,
    normal_length: f32,
    d: Vec3,
) -> DVec3 {
    let material = &scene.materials[sp.material as usize];
    let mat = &material.at(sp.uv);
    let wo = -d;
    let n = if m.has(Mistake::NormalsNotRenormalised) {
        sp.ns * normal_length
    } else {
        sp.ns
    };
    // An emitting surface shows its emission (and lights nothing in this model).
    let mut col = material.emission.as_dvec3();
    for light in &scene.lights {
        let Some(inc) = incident(light, sp.p, n, d, s.line_light, m) else {
            continue;
        };
        let f = brdf(mat, wo, inc.wi, n);
        if f.max_element() <= 0.0 {
            continue;
        }
        let seen = || match inc.from {
            Some(q) => sp.sees_point(scene, q),
            None => sp.sees_direction(scene, inc.wi),
        };
        if s.shadows && !seen() {
            continue;
        }
        let mut term = f * inc.e;
        if s.light_attenuation {
            term *= match inc.from {
                Some(q) => light_leg_transmittance(s, sp.p.as_dvec3(), q.as_dvec3()),
                None => s.fog.as_ref().map_or(1.0, |fog| {
                    (-fog.optical_depth(sp.p.as_dvec3(), inc.wi.as_dvec3(), f64::INFINITY)).exp()
                }),
            };
        }
        col += term;
    }
    if s.ambient && !m.has(Mistake::NoAmbient) {
        col += mat.ambient_reflectance().as_dvec3() * scene.environment.as_dvec3();
    }
    col
}

/// exp(-tau) of the contract's fog from p to q (1 without fog).
fn light_leg_transmittance(s: &RasterSettings, p: DVec3, q: DVec3) -> f64 {
    let Some(fog) = &s.fog else {
        return 1.0;
    };
    let v = q - p;
    let len = v.length();
    if !(len > 0.0) {
        return 1.0;
    }
    (-fog.optical_depth(p, v / len, len)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_pairs_respect_groups() {
        for m in Mistake::ALL {
            assert_eq!(Mistake::from_name(m.name()), Some(m));
            assert_eq!(Mistakes::from_name(m.name()), Some(Mistakes::one(m)));
        }
        let p = Mistakes::pair(Mistake::NoAmbient, Mistake::ViewDepthFog).unwrap();
        assert_eq!(p.name(), "view_depth_fog+no_ambient");
        assert_eq!(Mistakes::from_name(&p.name()), Some(p));
        assert!(Mistakes::pair(Mistake::NoGamma, Mistake::GammaTwice).is_none());
        assert!(Mistakes::pair(Mistake::LineMidpoint, Mistake::LineUnclamped).is_none());
        assert!(Mistakes::pair(Mistake::NoAmbient, Mistake::NoAmbient).is_none());
        assert_eq!(Mistakes::from_name("clean"), Some(Mistakes::CLEAN));
        assert_eq!(Mistakes::from_name("no_such"), None);
        let g = Mistakes::pair(Mistake::NoGamma, Mistake::NoAmbient).unwrap();
        assert_eq!(g.linear_part(), Mistakes::one(Mistake::NoAmbient));
    }

    #[test]
    fn display_mistakes_follow_their_curves() {
        let g = Encoding::Gamma(2.2);
        let x = 0.2f32;
        let clean = display(x, g, Mistakes::CLEAN);
        assert!((clean - 0.2f32.powf(1.0 / 2.2)).abs() < 1e-6);
        assert_eq!(display(x, g, Mistakes::one(Mistake::NoGamma)), x);
        let twice = display(x, g, Mistakes::one(Mistake::GammaTwice));
        assert!((twice - 0.2f32.powf(1.0 / 4.84)).abs() < 1e-6);
        let srgb = display(x, g, Mistakes::one(Mistake::SrgbForGamma));
        assert!((srgb - Encoding::Srgb.encode(x)).abs() < 1e-7);
        assert_eq!(display(3.0, g, Mistakes::CLEAN), 1.0);
        assert_eq!(display(f32::NAN, g, Mistakes::CLEAN), 0.0);
        assert_eq!(display(-1.0, g, Mistakes::CLEAN), 0.0);
    }

    #[test]
    fn the_infinite_line_and_the_segment_agree_between_the_ends() {
        let (a, b) = (DVec3::new(-1.0, 2.0, 0.0), DVec3::new(1.0, 2.0, 0.0));
        let inside = DVec3::new(0.3, 0.0, 0.5);
        assert!(
            (closest_point_on_line(inside, a, b) - closest_point_on_segment(inside, a, b)).length()
                < 1e-12
        );
        let beyond = DVec3::new(4.0, 0.0, 0.0);
        assert_eq!(
            closest_point_on_line(beyond, a, b),
            DVec3::new(4.0, 2.0, 0.0)
        );
        assert_eq!(closest_point_on_segment(beyond, a, b), b);
    }
}
