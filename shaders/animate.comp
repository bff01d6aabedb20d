#version 430
// GPU crowd animation (player.rendering.gpu_animation). One source, four passes chosen by a
// define the loader puts after the #version line:
//   PASS_ANIMATE  one invocation per instance: evaluate every channel lane at the instance's
//                 clip time into Pose, then compose local TRS over the rest pose and run the
//                 hierarchy in topological order into World (skeleton space, column vectors;
//                 each affine matrix stored as its top three rows). With GENERATED_MAIN the
//                 main comes after this file, written per clip (animate_source.py), and may
//                 also write meshes' instance rows itself.
//   PASS_ROWS     one invocation per (instance, mesh node): a GpuMesh instance row, the top
//                 three rows of placement * world[node], written straight into its buffer
//                 (with GENERATED_MAIN: one invocation per instance, several meshes).
//   PASS_TINTS    one invocation per (instance, mesh node): the tint of each of a mesh's rows,
//                 into its tints buffer (once).
//   PASS_PALETTE  one invocation per (instance, joint): the joint matrix
//                 inverse(world[mesh node]) * world[joint] * inverse_bind, stored as 4 texels
//                 (its columns) of the mesh's RGBA32F palette texture.
// It mirrors player.animation (extrapolation.map_time, packed_curves, packed_rotations) in
// float32; the data layout is written by gpu_animation/lanes.py (std430, vec4-aligned).
layout(local_size_x = LOCAL_SIZE) in;

#include "animate_common.glsl"

#ifdef PASS_ANIMATE
layout(std430, binding = 0) readonly buffer Times { double times[]; };  // float64: see map_time
layout(std430, binding = 2) readonly buffer KeyTimes { KeyTime key_times[]; };
#ifdef KEYS_UNIFORM
// The keys in a uniform block, where they fit and llvmpipe reads them faster (GpuClip decides).
layout(std140, binding = 3) uniform KeyData { vec4 key_data[KEYS_UNIFORM]; };
#else
layout(std430, binding = 3) readonly buffer KeyData { vec4 key_data[]; };    // KEY_STRIDE per key
#endif
layout(std430, binding = 13) readonly buffer Buckets { ivec2 bucket_spans[]; };  // per channel grid: first, last span
// Every declared block counts against the limit of 8 or more, so a generated main declares
// only the outputs it writes (and needs no tables: they are its constants).
#ifndef GENERATED_MAIN
layout(std430, binding = 1) readonly buffer Channels { Channel channels[]; };
layout(std430, binding = 4) readonly buffer Nodes { Node nodes[]; };         // topological order
layout(std430, binding = 5) buffer Pose { vec4 pose[]; };                    // instance-major lanes
layout(std430, binding = 6) writeonly buffer World { vec4 world[]; };  // 3 rows per node, instance-major
#endif

uniform int u_count;
uniform int u_channel_count;
uniform int u_node_count;

// The span k with key k <= t < key k+1, or the padding span k = count-1 when t is the last key
// (it holds that key, so on-key values are exact without a test), by the comparisons the CPU
// makes: the local time and the keys' times in float64. The time's bucket (an even grid over
// the key range, indexed in float32) holds the first and last span it can lie in, and a binary
// search between them finds it. Every instance of a channel takes the same number of halvings
// (track.z, the most any bucket needs), each a select rather than a branch: no loop runs longer
// for some invocations than for others, however unevenly the keys lie.
int find_span(Channel channel, Local local) {
    int first = channel.info.y;
    int bucket = clamp(int(local.time * channel.range.w), 0, channel.modes.w - 1);
    ivec2 bounds = bucket_spans[channel.modes.z + bucket];
    int span = bounds.x;
    int size = bounds.y - bounds.x + 1;
    for (int halving = 0; halving < channel.track.z; ++halving) {
        int step = size >> 1;
        span = key_times[first + span + step].time <= local.exact ? span + step : span;
        size -= step;
    }
    return span;
}

// extrapolation.map_time for one channel: local time in [t_first, t_last] plus its extras.
// In double precision, operation for operation as on the CPU, so that a clip time of hours or
// days (float32 resolves 8 ms at one day) still maps to the right local time; what comes out
// is the local time itself in float64 (the span search and u compare it with the keys' float64
// times, as the CPU does) and the time since the channel's first key in float32 (only to pick
// the search's bucket); cycle counts and overshoots stay float64.
Local map_time(double t, Channel channel) {
    double first = channel.ends.x;
    double last = channel.ends.y;
    double period = last - first;
    Local local;
    local.exact = first;  // on the first key
    local.time = 0.0;
    local.cycles = 0.0LF;
    local.overshoot = 0.0LF;
    local.before = t < first;
    if (!(period > 0.0LF)) {
        return local;  // one key: constant
    }
    int mode = local.before ? channel.modes.x : (t > last ? channel.modes.y : -1);
    if (mode == -1 || mode == CONSTANT || mode == LINEAR) {
        local.exact = clamp(t, first, last);
        local.time = float(local.exact - first);
        if (mode == LINEAR) {
            local.overshoot = t - (local.before ? first : last);
        }
        return local;
    }
    double rel = t - first;
    double cycles = floor(rel / period);
    double offset = clamp(rel - cycles * period, 0.0LF, period);
    bool mirrored = mode == BOUNCE && mod(cycles, 2.0LF) != 0.0LF;
    local.exact = clamp(mirrored ? last - offset : first + offset, first, last);
    local.time = float(local.exact - first);
    if (mode == CYCLE_OFFSET) {
        local.cycles = cycles;
    }
    return local;
}

// A vector lane: Horner per span (exact on keys: D is the key, or is fixed up where a rule
// starts the span elsewhere, and the last key has a padding span), then cycle_offset shifts and
// linear overshoots.
vec4 vector_lane(Channel channel, Local local, int span, float u) {
    int d = channel.info.w + span * KEY_STRIDE;
    vec4 value = key_data[d + 4] + u * (key_data[d + 3] + u * (key_data[d + 2] + u * key_data[d + 1]));
#if HAS_KEY_FIX
    // A step_next span holds the next key, but on its own key: the key. "On the key" is told in
    // float64, as on the CPU: a time a denormal past a key at 0 has u = 0 in float32.
    if (channel.track.y != 0 && local.exact == key_times[channel.info.y + span].time) {
        value = key_data[d];
    }
#endif
#if HAS_CYCLE_OFFSET
    value += float(local.cycles) * channel.delta;
#endif
#if HAS_LINEAR
    value += float(local.overshoot) * (local.before ? channel.slope_pre : channel.slope_post);
#endif
    return value;
}

// A rotation lane: step / slerp / squad / cubic, then cycles and overshoots. On a key u is 0
// and the arcs give the key itself (the last key has a padding span holding it).
vec4 rotation_lane(Channel channel, Local local, int span, float u) {
    int kind = channel.info.x;
    int d = channel.info.w + span * KEY_STRIDE;
    vec4 key = key_data[d];
    vec4 q = key;
#if HAS_STEP
    if (kind != ROTATION_STEP)
#endif
    {
        // Only the kinds the clip has are compiled in (HAS_*, set per clip by compute.py):
        // llvmpipe would otherwise run every kind's code under masks.
#if HAS_CUBIC
        if (kind == ROTATION_CUBIC) {
            q = key_data[d + 4] + u * (key_data[d + 3] + u * (key_data[d + 2] + u * key_data[d + 1]));
            float len = length(q);
            q = len == 0.0 || u == 0.0 ? key : q / len;  // a cubic through zero has no rotation: hold
        } else
#endif
        {
#if HAS_SLERP || HAS_SQUAD
            q = arc_slerp(key, key_data[d + 1], u);
#if HAS_SQUAD
            if (kind == ROTATION_SQUAD && u != 0.0) {
                vec4 inner = arc_slerp(key_data[d + 2], key_data[d + 3], u);
                q = slerp(q, inner, 2.0 * u * (1.0 - u));
            }
#endif
#endif
        }
    }
#if HAS_CYCLE_OFFSET
    if (local.cycles != 0.0LF) {
        q = normalize(qmul(qexp_turn(local.cycles * channel.delta64.xyz), q));
    }
#endif
#if HAS_LINEAR
    if (local.overshoot != 0.0LF) {
        dvec4 velocity = local.before ? channel.slope_pre64 : channel.slope_post64;
        q = normalize(qmul(q, qexp_turn(velocity.xyz * local.overshoot)));
    }
#endif
    return q;
}

// Where the mapped time lies in its span, 0 .. 1 (0 on the span's key). Lanes on one key
// track share it (the generated pass computes it once per track).
float span_u(Channel channel, Local local, int span) {
    KeyTime start = key_times[channel.info.y + span];
    // In float64, as on the CPU: in float32 the time since the first key resolves only 0.24 ms
    // an hour into a clip, 3 % of a 120 Hz span.
    return float((local.exact - start.time) * double(start.inv_dt));
}

vec4 evaluate(Channel channel, Local local, int span, float u) {
#if HAS_VECTOR
#if HAS_STEP || HAS_SLERP || HAS_SQUAD || HAS_CUBIC
    if (channel.info.x == VECTOR)
#endif
    {
        return vector_lane(channel, local, span, u);
    }
#endif
    return rotation_lane(channel, local, span, u);
}

// The linear part R * S of a local transform, from a unit quaternion (x, y, z, w) and a scale.
mat3 rotation_scale(vec4 q, vec3 s) {
    float x = q.x, y = q.y, z = q.z, w = q.w;
    vec3 c0 = vec3(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w));
    vec3 c1 = vec3(2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w));
    vec3 c2 = vec3(2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y));
    return mat3(c0 * s.x, c1 * s.y, c2 * s.z);
}

#ifndef GENERATED_MAIN
// The loop pass: any clip, its tables read from the storage buffers. Most clips instead get a
// main written for them (gpu_animation/animate_source.py, appended after this file), which
// calls the functions above with their tables as constants.
void main() {
    int instance = invocation_index();
    if (instance >= u_count) {
        return;
    }
    double t = times[instance];
    int lanes = instance * u_channel_count;
    // Lanes sharing a key track (flagged by the packer) reuse one mapped time and span.
    Local local;
    int span = 0;
    for (int c = 0; c < u_channel_count; ++c) {
        Channel channel = channels[c];
        if (c == 0 || channel.track.x == 0) {
            local = map_time(t, channel);
            span = find_span(channel, local);
        }
        pose[lanes + c] = evaluate(channel, local, span, span_u(channel, local, span));
    }
    // Affine world transforms (linear part, translation) of the nodes done so far.
    mat3 linear[NODE_COUNT];
    vec3 offset[NODE_COUNT];
    int rows = instance * u_node_count * 3;
    for (int n = 0; n < u_node_count; ++n) {
        ivec4 links = nodes[n].links;
        ivec4 flags = nodes[n].flags;
        mat3 m;
        vec3 p;
        if (flags.y != 0) {
            mat4 fixed_matrix = nodes[n].local_rest;
            m = mat3(fixed_matrix);
            p = fixed_matrix[3].xyz;
        } else {
            p = links.y >= 0 ? pose[lanes + links.y].xyz : nodes[n].translation.xyz;
            vec4 rotation = links.z >= 0 ? pose[lanes + links.z] : nodes[n].rotation;
            vec3 scale = links.w >= 0 ? pose[lanes + links.w].xyz : nodes[n].scale.xyz;
            m = rotation_scale(rotation, scale);
        }
        if (links.x >= 0) {
            p = linear[links.x] * p + offset[links.x];
            m = linear[links.x] * m;
        }
        linear[flags.x] = m;
        offset[flags.x] = p;
        int row = rows + flags.x * 3;
        world[row] = vec4(m[0].x, m[1].x, m[2].x, p.x);
        world[row + 1] = vec4(m[0].y, m[1].y, m[2].y, p.y);
        world[row + 2] = vec4(m[0].z, m[1].z, m[2].z, p.z);
    }
}
#endif
#endif

#if defined(PASS_ROWS) || defined(PASS_PALETTE)
layout(std430, binding = 6) readonly buffer World { vec4 world[]; };

// World matrix ``slot`` (instance * nodes + node) from its three stored rows.
mat4 world_matrix(int slot) {
    return transpose(mat4(world[3 * slot], world[3 * slot + 1], world[3 * slot + 2], vec4(0.0, 0.0, 0.0, 1.0)));
}
#endif

#ifdef PASS_TINTS
// The tints of a mesh's rows (a buffer of their own; written once, they do not change).
layout(std430, binding = 8) readonly buffer Tints { vec4 tints[]; };
layout(std430, binding = 9) readonly buffer Slots { int slots[]; };       // output instance of each
layout(std430, binding = 11) writeonly buffer RowTints { vec4 row_tints[]; };  // the GpuMesh's tints

uniform int u_count;
uniform int u_mesh_node_count;

void main() {
    int index = invocation_index();
    if (index >= u_count * u_mesh_node_count) {
        return;
    }
    int instance = index / u_mesh_node_count;
    row_tints[slots[instance] * u_mesh_node_count + index - instance * u_mesh_node_count] = tints[instance];
}
#endif

#ifdef PASS_ROWS
layout(std430, binding = 7) readonly buffer Placement { mat4 placement[]; };
layout(std430, binding = 9) readonly buffer Slots { int slots[]; };       // output instance of each

uniform int u_count;

#ifndef GENERATED_MAIN
// The loop rows pass: one mesh. A generated one (animate_source.rows_main, appended after this
// file) writes several meshes' rows in one dispatch, one invocation per instance.
layout(std430, binding = 10) readonly buffer MeshNodes { int mesh_nodes[]; };
layout(std430, binding = 11) writeonly buffer Rows { vec4 rows[]; };     // the GpuMesh's rows, 3 each

uniform int u_node_count;
uniform int u_mesh_node_count;
uniform int u_placement_only;  // 1: a skinned mesh's rows, the placement alone (its palette moves it)

void main() {
    int index = invocation_index();
    if (index >= u_count * u_mesh_node_count) {
        return;
    }
    int instance = index / u_mesh_node_count;
    int j = index - instance * u_mesh_node_count;
    int row = (slots[instance] * u_mesh_node_count + j) * 3;
    mat4 model = placement[instance];
    if (u_placement_only == 0) {
        model = model * world_matrix(instance * u_node_count + mesh_nodes[j]);
    }
    rows[row] = vec4(model[0].x, model[1].x, model[2].x, model[3].x);
    rows[row + 1] = vec4(model[0].y, model[1].y, model[2].y, model[3].y);
    rows[row + 2] = vec4(model[0].z, model[1].z, model[2].z, model[3].z);
}
#endif
#endif

#ifdef PASS_PALETTE
struct Joint {
    ivec4 node;  // joint node, 0, 0, 0
    mat4 inverse_bind;
};
layout(std430, binding = 9) readonly buffer Slots { int slots[]; };
layout(std430, binding = 12) readonly buffer Joints { Joint joints[]; };
layout(rgba32f, binding = 0) writeonly uniform image2D u_palette;

uniform int u_count;
uniform int u_node_count;
uniform int u_joint_count;  // the skin's joints and, last, the mesh node (its unmoved vertices)
uniform int u_mesh_node;

void main() {
    int index = invocation_index();
    if (index >= u_count * u_joint_count) {
        return;
    }
    int instance = index / u_joint_count;
    int j = index - instance * u_joint_count;
    int base = instance * u_node_count;
    // In the skeleton's frame: the rows hold the placement alone (glTF ignores the mesh node's
    // own transform, so nothing inverts it).
    mat4 matrix = j == u_joint_count - 1
        ? world_matrix(base + u_mesh_node)
        : world_matrix(base + joints[j].node.x) * joints[j].inverse_bind;
    int texel = (slots[instance] * u_joint_count + j) * 4;
    int width = imageSize(u_palette).x;  // rows as wide as the texture (gpu_mesh.data_shape)
    for (int column = 0; column < 4; ++column) {
        int at = texel + column;
        imageStore(u_palette, ivec2(at % width, at / width), matrix[column]);
    }
}
#endif
