#version 430
// The slicing renderer's proxy polygons (lic3d/slabs.py): NDC positions, at depth 0.5 (the
// mask pass writes 0 or 1 around it; shaders/slicing.frag).
in vec2 a_ndc;
void main() {
    gl_Position = vec4(a_ndc, 0.0, 1.0);
}
