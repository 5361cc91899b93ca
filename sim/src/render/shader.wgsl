// One camera's uniforms; the renderer binds a different slice of the buffer per camera.
struct Camera {
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    eye: vec4<f32>,          // w: far distance
    sun_dir: vec4<f32>,
    sun: vec4<f32>,
    ambient: vec4<f32>,
    sky_zenith: vec4<f32>,
    sky_horizon: vec4<f32>,
    headlight: vec4<f32>,    // xyz: the car's forward direction; w: strength (0 = off)
};

@group(0) @binding(0) var<uniform> cam: Camera;

struct SceneIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec4<f32>,
};

struct SceneOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec4<f32>,
};

@vertex
fn vs_scene(v: SceneIn) -> SceneOut {
    var out: SceneOut;
    out.clip = cam.view_proj * vec4<f32>(v.position, 1.0);
    out.world = v.position;
    out.normal = v.normal;
    out.colour = v.colour;
    return out;
}

fn hash2(p: vec2<f32>) -> f32 {
    return fract(sin(dot(p, vec2<f32>(127.1, 311.7))) * 43758.5453);
}

@fragment
fn fs_scene(f: SceneOut) -> @location(0) vec4<f32> {
    var base = f.colour.rgb;
    let material = f.colour.a;
    // Facades: rows of dark windows, from the world position (no textures to sample).
    let along = fract((f.world.x + f.world.z) * 0.35);
    let floor_phase = fract(f.world.y / 3.2);
    let is_window = along > 0.4 && floor_phase > 0.35 && floor_phase < 0.8 && f.world.y > 1.0;
    let facade = material > 0.5 && material < 1.5;
    base = select(base, mix(base, vec3<f32>(0.10, 0.13, 0.18), 0.75), facade && is_window);
    // Grass: patchy, so that motion over it is visible.
    let grass = material > 1.5;
    let speckle = hash2(floor(f.world.xz * 0.5));
    base = select(base, base * (0.8 + 0.4 * speckle), grass);

    let n = normalize(f.normal);
    let diffuse = max(dot(n, cam.sun_dir.xyz), 0.0);
    let d = distance(f.world, cam.eye.xyz);
    // Headlights: a cone along the car's heading from the camera, fading with distance.
    let to_frag = (f.world - cam.eye.xyz) / max(d, 0.01);
    let cone = smoothstep(0.82, 0.97, dot(to_frag, cam.headlight.xyz));
    // sqrt(cos): the beam is aimed down at the road, which a camera sees at a grazing angle.
    let facing = sqrt(max(dot(n, -to_frag), 0.0));
    let beam = cam.headlight.w * cone * facing * 120.0 / (d * d + 60.0);
    var c = base * (cam.ambient.rgb + cam.sun.rgb * diffuse + vec3<f32>(1.0, 0.95, 0.85) * beam);
    let fog = smoothstep(cam.eye.w * 0.45, cam.eye.w, d);
    c = mix(c, cam.sky_horizon.rgb, fog);
    return vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}

struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs_sky(@builtin(vertex_index) i: u32) -> SkyOut {
    // One triangle covering the viewport.
    let x = f32(i32(i & 1u) * 4 - 1);
    let y = f32(i32(i >> 1u) * 4 - 1);
    var out: SkyOut;
    out.clip = vec4<f32>(x, y, 1.0, 1.0);
    out.ndc = vec2<f32>(x, y);
    return out;
}

@fragment
fn fs_sky(f: SkyOut) -> @location(0) vec4<f32> {
    let p = cam.inv_view_proj * vec4<f32>(f.ndc, 1.0, 1.0);
    let dir = normalize(p.xyz / p.w - cam.eye.xyz);
    let up = clamp(dir.y, 0.0, 1.0);
    var c = mix(cam.sky_horizon.rgb, cam.sky_zenith.rgb, sqrt(up));
    let sun_glow = pow(max(dot(dir, cam.sun_dir.xyz), 0.0), 64.0);
    c = c + cam.sun.rgb * sun_glow * 0.6;
    return vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}
