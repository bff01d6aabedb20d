// Normals into world space: by the cofactor matrix (det(m) times the inverse transpose), with
// the determinant's sign taken out, of m scaled to entries of at most 1 (a positive factor,
// which turns no normal). It needs no inverse: a matrix that flattens a mesh along an axis
// (a scale of 0 there, or 1e-20, whose inverse float32 cannot hold) keeps the normals of its
// flat surfaces, which the inverse had made NaN. For an invertible m the direction is the
// inverse transpose's, and a rigid mesh's normals keep their relative lengths.
vec3 world_normal(mat3 m, vec3 normal) {
    vec3 largest = max(max(abs(m[0]), abs(m[1])), abs(m[2]));
    float size = max(max(largest.x, largest.y), largest.z);
    if (size > 0.0) {
        m /= size;
    }
    mat3 cofactor = mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1]));
    return (determinant(m) < 0.0 ? -1.0 : 1.0) * (cofactor * normal);
}
