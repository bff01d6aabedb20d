// Codes, data layouts and quaternion helpers of animate.comp (see player/rendering/gpu_animation/lanes.py).
const int KEY_STRIDE = 5;  // vec4 slots per key in KeyData

// Channel kinds: a vector lane, or a rotation with rules.RotationInterpolation + 1.
const int VECTOR = 0;
const int ROTATION_STEP = 1;
const int ROTATION_SLERP = 2;
const int ROTATION_SQUAD = 3;
const int ROTATION_CUBIC = 4;

// rules.Extrapolation
const int CONSTANT = 0;
const int LINEAR = 1;
const int CYCLE = 2;
const int CYCLE_OFFSET = 3;
const int BOUNCE = 4;

const float PI = 3.14159265358979;

// One channel lane (a vector channel of D > 4 components takes ceil(D / 4) lanes).
struct Channel {
    ivec4 info;       // kind, first key (KeyTimes index), key count, first KeyData slot
    ivec4 modes;      // pre, post, first bucket (Buckets index), bucket count
    vec4 range;       // 0, t_last - t_first, t_last - t_first, buckets per second (times since the first key)
    dvec2 ends;       // t_first, t_last in float64: clip times are mapped in double precision
    vec4 slope_pre;   // vector: slope before the first key; rotation: body-frame velocity
    vec4 slope_post;  // the same after the last key
    vec4 delta;       // vector: last - first value; rotation: log(q_last q_first^-1)
    ivec4 track;      // x: 1 when keyed at the previous lane's times with its modes;
                      // y: 1 when a span does not start at its key (step_next);
                      // z: the halvings of find_span's binary search within a bucket
    // Rotation lanes: delta and the velocities again in float64, so that the angle turned by
    // cycles or an overshoot is found (and reduced modulo 2 pi) in double precision.
    dvec4 delta64;
    dvec4 slope_pre64;
    dvec4 slope_post64;
};

// One key's time in float64 (the span search and u compare the local time with it, as the CPU
// does) and 1/dt of the span it starts (0: the last key).
struct KeyTime {
    double time;
    float inv_dt;
};

// One skeleton node, in topological order (parents first).
struct Node {
    ivec4 links;      // parent node (-1: root), translation, rotation, scale lane (-1: rest)
    ivec4 flags;      // node index, 1 for a fixed-matrix node, 0, 0
    vec4 translation; // rest TRS
    vec4 rotation;
    vec4 scale;
    mat4 local_rest;  // the fixed matrix of matrix nodes
};

// A clip time mapped into one channel's key range (extrapolation.LocalTime): the time in the
// range in float32, the cycle count and overshoot in float64 (they grow with playback).
struct Local {
    float time;       // since the channel's first key in float32 (the span search's bucket)
    double exact;     // the local time itself in float64 (the span search and u, as on the CPU)
    double cycles;
    double overshoot;
    bool before;
};

// Hamilton product of quaternions (x, y, z, w).
vec4 qmul(vec4 a, vec4 b) {
    return vec4(a.w * b.xyz + b.w * a.xyz + cross(a.xyz, b.xyz), a.w * b.w - dot(a.xyz, b.xyz));
}

// sin(x) / x, by its series near 0.
float sinc(float x) {
    return abs(x) < 1e-3 ? 1.0 - x * x / 6.0 : sin(x) / x;
}

// exp of the pure quaternion (v, 0): (sin|v| v/|v|, cos|v|).
vec4 qexp(vec3 v) {
    float n = length(v);
    return vec4(v * sinc(n), cos(n));
}

// n (>= 0, below 2^53) modulo 2 pi in double, as exactly as the CPU's sin and cos reduce it:
// k 2 pi is formed exactly (Dekker's product: k and the double nearest 2 pi split in halves
// of 26 bits; fma does not fuse doubles on every driver, llvmpipe's among them), then the
// rest of 2 pi (2.4e-16) is taken off k times. One double 2 pi was off by 2.4e-16 a turn,
// 3.5 degrees after 4e15 radians. ``precise`` keeps the compiler from reassociating it.
double reduce_two_pi(double n) {
    const double HI = 6.283185307179586LF;
    const double HI_H = 6.283185362815857LF;
    const double HI_L = -5.563627070159782e-08LF;
    const double LO = 2.4492935982947064e-16LF;
    precise double k = floor(n / HI);
    precise double c = 134217729.0LF * k;
    precise double kh = c - (c - k);
    precise double kl = k - kh;
    precise double p = k * HI;
    precise double e = ((kh * HI_H - p) + kh * HI_L + kl * HI_H) + kl * HI_L;
    precise double r = (n - p) - e;
    precise double reduced = r - k * LO;
    return reduced;
}

// qexp of a turn given in float64 (cycles or overshoot times a rate): its length reduced
// modulo 2 pi in double first (exp repeats with that period), so the float32 rotation is as
// precise after a week of turning as after a second.
vec4 qexp_turn(dvec3 v) {
    // |v| summed in the CPU's order (quaternion.exp: x^2 + y^2, then + z^2): a dvec3 length()
    // or dot() may associate the sum otherwise (llvmpipe adds y^2 + z^2 first), and one ulp of
    // the angle, which is all float64 holds of a turn of 1e14 radians, is 0.03 there.
    precise double squares = v.x * v.x + v.y * v.y;
    precise double n = sqrt(squares + v.z * v.z);
    if (n < 1.0LF) {
        return qexp(vec3(v));
    }
    float reduced = float(reduce_two_pi(n));
    return vec4(vec3(v / n) * sin(reduced), cos(reduced));
}

// sin(x) for 0 <= x <= pi/2 (a slerp's h) by its Taylor polynomial to x^13 (the CPU sampler's
// block_kernels.quarter_sine goes to x^21 in float64): the truncation is below 1e-9, the
// result within 2 ulp, exactly 0 at x = 0. llvmpipe's sin() spends as much again on a general
// range reduction.
float half_sine(float x) {
    float x2 = x * x;
    float p = 1.0 / 6227020800.0;
    p = 1.0 / 39916800.0 - x2 * p;
    p = 1.0 / 362880.0 - x2 * p;
    p = 1.0 / 5040.0 - x2 * p;
    p = 1.0 / 120.0 - x2 * p;
    p = 1.0 / 6.0 - x2 * p;
    return x - x * x2 * p;
}

// Slerp along a stored arc (rotation_block.Arcs): start key a, and its unit perpendicular
// towards the end key scaled by half the 4D angle (one vec4 to load: its length is the half
// angle). cos and sin of the angle at u come from h = sin(u * half): 1 - 2h^2 and
// 2h sqrt(1 - h^2), exactly a at u = 0 and on arcs of zero angle.
vec4 arc_slerp(vec4 a, vec4 arc, float u) {
    float half_angle = length(arc);
    vec4 perpendicular = half_angle > 0.0 ? arc / half_angle : vec4(0.0);
    float h = half_sine(u * half_angle);
    float h2 = h * h;
    return (1.0 - 2.0 * h2) * a + (2.0 * h * sqrt(max(1.0 - h2, 0.0))) * perpendicular;
}

// quaternion.slerp(a, b, u, shortest=False) of unit quaternions, antipodal ends included.
vec4 slerp(vec4 a, vec4 b, float u) {
    float diff = length(a - b);
    float summ = length(a + b);
    if (summ < 1e-6) {
        vec4 perp = vec4(-a.y, a.x, -a.w, a.z);
        return cos(u * PI) * a + sin(u * PI) * perp;
    }
    float theta = 2.0 * atan(diff, summ);
    if (theta < 1e-4) {
        return normalize((1.0 - u) * a + u * b);
    }
    float inv_sin = 1.0 / sin(theta);
    return normalize((sin((1.0 - u) * theta) * inv_sin) * a + (sin(u * theta) * inv_sin) * b);
}

// This invocation's index: dispatches past 65535 groups run as rows of groups (gpu_animation.compute.dispatch).
int invocation_index() {
    uvec3 id = gl_GlobalInvocationID;
    return int(id.x + id.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x);
}
