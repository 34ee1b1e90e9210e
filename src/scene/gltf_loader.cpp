// glTF 2.0 loader: .gltf (external or embedded buffers) and .glb, flattened to
// world-space triangles and KHR_lights_punctual lights. tinygltf parses;
// everything it does not validate (references, ranges, types, the node tree)
// is checked here, so a malformed file becomes one InputError naming the file
// and never a crash.
#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "scene/scene.h"
#include "util/input_file.h"

namespace canopy {
namespace {

constexpr size_t kMaxTriangles = size_t{1} << 28;
constexpr size_t kMaxNodeDepth = 1024;
constexpr size_t kMaxJsonDepth = 512;
// The largest usable world-space coordinate: beyond it a box's surface area
// (2(xy + yz + zx)) overflows float and the builders' costs turn into NaN.
constexpr double kMaxCoordinate = 1e18;

std::string one_line(std::string s) {
    std::string out;
    out.reserve(s.size());
    for (size_t i = 0; i < s.size(); ++i) {
        char c = s[i];
        if (c == '\r' || c == '\n') {
            // Collapse runs of line breaks into a single separator.
            while (i + 1 < s.size() && (s[i + 1] == '\r' || s[i + 1] == '\n')) ++i;
            if (i + 1 < s.size()) out += "; ";
        } else {
            out += c;
        }
    }
    while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
    return out;
}

class Loader {
public:
    explicit Loader(const std::filesystem::path& file) : file_(file), label_(file.string()) {}

    Scene run();

private:
    [[noreturn]] void fail(const std::string& problem) const {
        throw InputError(one_line(label_ + ": " + problem));
    }
    void warn(const std::string& problem) { warnings_.push_back(one_line(label_ + ": " + problem)); }
    void check_textures();

    void parse();
    void check_json_depth(const char* data, size_t size) const;
    void build_materials(Scene& scene);
    void build_lights();
    void walk(Scene& scene, uint32_t default_material);
    void add_light(Scene& scene, int node_index, const tinygltf::Node& node, const glm::dmat4& world) const;
    void check_extension_is_object(const tinygltf::ExtensionMap& extensions, const std::string& raw,
                                   const char* name, const std::string& where) const;
    void add_primitive(Scene& scene, int mesh_index, size_t prim_index, const tinygltf::Primitive& prim,
                       const glm::dmat4& world, uint32_t default_material);

    struct View {  // a validated accessor: where element i starts is base + i*stride
        const unsigned char* base = nullptr;
        size_t stride = 0;
        size_t count = 0;
    };
    View accessor_view(int index, const char* what, int expect_type, size_t comp_size) const;
    std::vector<uint32_t> read_indices(int index, size_t vertex_count) const;
    std::vector<glm::vec3> read_positions(int index, const glm::dmat4& world) const;

    glm::dmat4 local_transform(int node_index) const;

    std::filesystem::path file_;
    std::string label_;
    tinygltf::Model model_;
    std::vector<Light> lights_;  // model_.lights, checked and converted; nodes place them
    std::vector<std::string> warnings_;  // what was skipped while the scene stayed usable
};

bool dummy_image_loader(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                        const unsigned char*, int, void*) {
    return true;  // images are not needed; never fail, never decode
}

uint32_t read_u32le(const unsigned char* p) {
    return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}

// Bracket nesting of a JSON text, skipping strings. tinygltf converts JSON to
// its Value tree recursively, so a pathologically deep document could exhaust
// the stack; refuse it before tinygltf sees it.
void Loader::check_json_depth(const char* data, size_t size) const {
    size_t depth = 0;
    bool in_string = false;
    for (size_t i = 0; i < size; ++i) {
        char c = data[i];
        if (in_string) {
            if (c == '\\') ++i;
            else if (c == '"') in_string = false;
        } else if (c == '"') {
            in_string = true;
        } else if (c == '{' || c == '[') {
            if (++depth > kMaxJsonDepth) fail("JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
        } else if (c == '}' || c == ']') {
            if (depth > 0) --depth;
        }
    }
}

void Loader::parse() {
    check_input_path(file_.string(), "glTF");
    std::ifstream in(file_, std::ios::binary);
    if (!in) fail("cannot open file");
    unsigned char header[20] = {};
    in.read(reinterpret_cast<char*>(header), sizeof header);
    size_t got = size_t(in.gcount());
    const bool magic = got >= 4 && std::memcmp(header, "glTF", 4) == 0;

    std::string ext = file_.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    const bool binary = magic || ext == ".glb";

    if (binary) {
        if (!magic) fail("not a glTF file (no binary glTF magic)");
        in.clear();
        in.seekg(0, std::ios::end);
        const uint64_t file_size = uint64_t(in.tellg());
        if (got < 20) fail("not a glTF file (truncated binary glTF header)");
        const uint32_t version = read_u32le(header + 4);
        const uint32_t length = read_u32le(header + 8);
        const uint32_t chunk_len = read_u32le(header + 12);
        const uint32_t chunk_type = read_u32le(header + 16);
        if (version != 2) fail("unsupported binary glTF version " + std::to_string(version));
        if (length > file_size) fail("binary glTF is truncated (header says " + std::to_string(length) + " bytes, file has " + std::to_string(file_size) + ")");
        if (chunk_type != 0x4E4F534Au) fail("binary glTF does not start with a JSON chunk");
        if (uint64_t(chunk_len) + 20 > length) fail("binary glTF JSON chunk runs past the end of the file");
        std::string json(chunk_len, '\0');
        in.seekg(20);
        in.read(json.data(), std::streamsize(chunk_len));
        if (size_t(in.gcount()) != chunk_len) fail("cannot read binary glTF JSON chunk");
        check_json_depth(json.data(), json.size());
    } else {
        in.clear();
        in.seekg(0);
        std::string json((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        size_t first = json.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
        if (first == std::string::npos || json[first] != '{') fail("not a glTF file (no JSON object)");
        check_json_depth(json.data(), json.size());
    }
    in.close();

    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(&dummy_image_loader, nullptr);
    // Keeps each object's "extensions" as written (extensions_json_string):
    // tinygltf's Value tree silently drops an extension that is not an object
    // and truncates integers to int, and raw_member recovers both.
    loader.SetStoreOriginalJSONForExtrasAndExtensions(true);
    std::string err, warn_text;
    bool ok = false;
    try {
        ok = binary ? loader.LoadBinaryFromFile(&model_, &err, &warn_text, file_.string())
                    : loader.LoadASCIIFromFile(&model_, &err, &warn_text, file_.string());
    } catch (const std::exception& e) {
        err = e.what();
        ok = false;
    }
    // tinygltf's warnings (a missing image file, for one) keep the scene usable.
    for (size_t start = 0; start < warn_text.size();) {
        size_t end = warn_text.find('\n', start);
        if (end == std::string::npos) end = warn_text.size();
        std::string line = warn_text.substr(start, end - start);
        if (line.find_first_not_of(" \t\r") != std::string::npos) warn(line);
        start = end + 1;
    }
    if (!ok) {
        err = one_line(err);
        if (err.empty()) err = "unknown parse error";
        fail("not a valid glTF file (" + err + ")");
    }
}

bool all_finite(const std::vector<double>& v) {
    return std::all_of(v.begin(), v.end(), [](double d) { return std::isfinite(d); });
}

// Finite and still finite once stored as a float.
bool finite_float(double d) {
    return std::isfinite(d) && std::fabs(d) <= double(std::numeric_limits<float>::max());
}

std::string number_text(double d) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", d);
    return buf;
}

// The raw text of member `key`'s value in the JSON object `text`, or nothing
// when it has no such member. `text` is tinygltf's re-serialisation of an
// "extensions" object (valid, compact JSON); keys are compared as written,
// which is exact for the plain ASCII names looked up here.
std::optional<std::string> raw_member(const std::string& text, const std::string& key) {
    size_t depth = 0;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (c == '{' || c == '[') {
            ++depth;
        } else if (c == '}' || c == ']') {
            if (depth > 0) --depth;
        } else if (c == '"') {
            size_t end = i + 1;
            while (end < text.size() && text[end] != '"') end += text[end] == '\\' ? 2 : 1;
            if (end >= text.size()) return std::nullopt;
            const size_t colon = text.find_first_not_of(" \t\r\n", end + 1);
            const bool is_key = depth == 1 && colon != std::string::npos && text[colon] == ':';
            if (is_key && text.compare(i + 1, end - i - 1, key) == 0) {
                const size_t start = text.find_first_not_of(" \t\r\n", colon + 1);
                if (start == std::string::npos) return std::nullopt;
                size_t j = start, nest = 0;
                bool in_string = false;
                for (; j < text.size(); ++j) {
                    const char v = text[j];
                    if (in_string) {
                        if (v == '\\') ++j;
                        else if (v == '"') in_string = false;
                    } else if (v == '"') {
                        in_string = true;
                    } else if (v == '{' || v == '[') {
                        ++nest;
                    } else if (v == '}' || v == ']') {
                        if (nest == 0) break;
                        --nest;
                    } else if (v == ',' && nest == 0) {
                        break;
                    }
                }
                const size_t last = text.find_last_not_of(" \t\r\n", j - 1);
                return text.substr(start, last + 1 - start);
            }
            i = end;
        }
    }
    return std::nullopt;
}

// A Value that is an array of exactly 3 numbers.
bool is_number3(const tinygltf::Value& v) {
    if (!v.IsArray() || v.ArrayLen() != 3) return false;
    for (int k = 0; k < 3; ++k)
        if (!v.Get(k).IsNumber()) return false;
    return true;
}

glm::dmat4 Loader::local_transform(int n) const {
    const tinygltf::Node& node = model_.nodes[size_t(n)];
    const std::string where = "node " + std::to_string(n);
    if (!node.matrix.empty()) {
        if (node.matrix.size() != 16) fail(where + " matrix has " + std::to_string(node.matrix.size()) + " values, not 16");
        if (!all_finite(node.matrix)) fail(where + " matrix is not finite");
        return glm::make_mat4(node.matrix.data());  // column-major, as glTF
    }
    glm::dmat4 m(1.0);
    if (!node.translation.empty()) {
        if (node.translation.size() != 3 || !all_finite(node.translation)) fail(where + " has an invalid translation");
        m = glm::translate(m, glm::dvec3(node.translation[0], node.translation[1], node.translation[2]));
    }
    if (!node.rotation.empty()) {
        if (node.rotation.size() != 4 || !all_finite(node.rotation)) fail(where + " has an invalid rotation");
        glm::dquat q(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);  // w, x, y, z
        double len = glm::length(q);
        if (!(len > 1e-12)) fail(where + " has a zero rotation quaternion");
        m = m * glm::mat4_cast(q / len);
    }
    if (!node.scale.empty()) {
        if (node.scale.size() != 3 || !all_finite(node.scale)) fail(where + " has an invalid scale");
        m = glm::scale(m, glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
    }
    return m;
}

const char* type_name(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return "SCALAR";
        case TINYGLTF_TYPE_VEC2: return "VEC2";
        case TINYGLTF_TYPE_VEC3: return "VEC3";
        case TINYGLTF_TYPE_VEC4: return "VEC4";
        case TINYGLTF_TYPE_MAT2: return "MAT2";
        case TINYGLTF_TYPE_MAT3: return "MAT3";
        case TINYGLTF_TYPE_MAT4: return "MAT4";
        default: return "unknown";
    }
}

// Checks accessor `index` (type, component size, sparse, views, ranges) and
// returns where its elements are. `comp_size` is the already-checked size of
// one component; the accessor must be of `expect_type` with one component per
// TINYGLTF_TYPE_SCALAR / VEC3.
Loader::View Loader::accessor_view(int index, const char* what, int expect_type, size_t comp_size) const {
    if (index < 0 || size_t(index) >= model_.accessors.size())
        fail(std::string(what) + " accessor " + std::to_string(index) + " does not exist (" +
             std::to_string(model_.accessors.size()) + " accessors)");
    const tinygltf::Accessor& acc = model_.accessors[size_t(index)];
    const std::string where = "accessor " + std::to_string(index);
    if (acc.type != expect_type)
        fail(where + " (" + what + ") is " + type_name(acc.type) + ", expected " + type_name(expect_type));
    if (acc.sparse.isSparse) fail(where + " is sparse (sparse accessors are not supported)");
    if (acc.bufferView < 0) fail(where + " has no buffer view");
    if (size_t(acc.bufferView) >= model_.bufferViews.size())
        fail(where + " refers to buffer view " + std::to_string(acc.bufferView) + ", which does not exist");
    const tinygltf::BufferView& bv = model_.bufferViews[size_t(acc.bufferView)];
    const std::string vwhere = "buffer view " + std::to_string(acc.bufferView);
    if (bv.buffer < 0 || size_t(bv.buffer) >= model_.buffers.size())
        fail(vwhere + " refers to buffer " + std::to_string(bv.buffer) + ", which does not exist");
    const tinygltf::Buffer& buf = model_.buffers[size_t(bv.buffer)];
    if (bv.byteOffset > buf.data.size() || bv.byteLength > buf.data.size() - bv.byteOffset)
        fail(vwhere + " (offset " + std::to_string(bv.byteOffset) + ", length " + std::to_string(bv.byteLength) +
             ") reads past the end of buffer " + std::to_string(bv.buffer) + " (" + std::to_string(buf.data.size()) +
             " bytes)");

    const size_t ncomp = expect_type == TINYGLTF_TYPE_VEC3 ? 3 : 1;
    const size_t elem = comp_size * ncomp;
    const size_t stride = bv.byteStride ? bv.byteStride : elem;
    if (stride < elem)
        fail(vwhere + " byteStride " + std::to_string(stride) + " is smaller than an element of " + where);

    View v;
    v.stride = stride;
    v.count = acc.count;
    if (acc.byteOffset > bv.byteLength) fail(where + " reads past the end of " + vwhere);
    if (acc.count > 0) {
        const size_t room = bv.byteLength - acc.byteOffset;  // bytes available from the accessor start
        const size_t n1 = acc.count - 1;
        // Need: stride*n1 + elem <= room, without overflow.
        if (elem > room || n1 > (room - elem) / stride) fail(where + " reads past the end of " + vwhere);
    }
    v.base = buf.data.data() + bv.byteOffset + acc.byteOffset;
    return v;
}

std::vector<uint32_t> Loader::read_indices(int index, size_t vertex_count) const {
    if (index < 0 || size_t(index) >= model_.accessors.size())
        fail("index accessor " + std::to_string(index) + " does not exist (" + std::to_string(model_.accessors.size()) +
             " accessors)");
    const int ct = model_.accessors[size_t(index)].componentType;
    size_t cs = 0;
    if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) cs = 1;
    else if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) cs = 2;
    else if (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) cs = 4;
    else
        fail("accessor " + std::to_string(index) + " (indices) has component type " + std::to_string(ct) +
             ", expected UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
    View v = accessor_view(index, "indices", TINYGLTF_TYPE_SCALAR, cs);
    std::vector<uint32_t> out(v.count);
    for (size_t i = 0; i < v.count; ++i) {
        const unsigned char* p = v.base + i * v.stride;
        uint32_t x;
        if (cs == 1) {
            x = p[0];
        } else if (cs == 2) {
            uint16_t s;
            std::memcpy(&s, p, 2);
            x = s;
        } else {
            std::memcpy(&x, p, 4);
        }
        if (x >= vertex_count)
            fail("accessor " + std::to_string(index) + ": index " + std::to_string(i) + " has value " + std::to_string(x) +
                 ", out of range for " + std::to_string(vertex_count) + " vertices");
        out[i] = x;
    }
    return out;
}

// World-space positions. A vertex that is NaN or infinite, or beyond
// kMaxCoordinate, after the node transform is kept as NaN: the triangles that
// use it are dropped (and counted), so it never reaches the structures.
std::vector<glm::vec3> Loader::read_positions(int index, const glm::dmat4& world) const {
    if (index >= 0 && size_t(index) < model_.accessors.size() &&
        model_.accessors[size_t(index)].componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
        fail("accessor " + std::to_string(index) + " (POSITION) has component type " +
             std::to_string(model_.accessors[size_t(index)].componentType) + ", expected FLOAT");
    View v = accessor_view(index, "POSITION", TINYGLTF_TYPE_VEC3, 4);
    std::vector<glm::vec3> out(v.count);
    for (size_t i = 0; i < v.count; ++i) {
        float f[3];
        std::memcpy(f, v.base + i * v.stride, sizeof f);
        glm::dvec4 w = world * glm::dvec4(double(f[0]), double(f[1]), double(f[2]), 1.0);
        const bool usable = std::fabs(w.x) <= kMaxCoordinate && std::fabs(w.y) <= kMaxCoordinate &&
                            std::fabs(w.z) <= kMaxCoordinate;  // false for NaN too
        out[i] = usable ? glm::vec3(float(w.x), float(w.y), float(w.z)) : glm::vec3(std::nanf(""));
    }
    return out;
}

void Loader::add_primitive(Scene& scene, int mesh_index, size_t prim_index, const tinygltf::Primitive& prim,
                           const glm::dmat4& world, uint32_t default_material) {
    const std::string where = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(prim_index);
    uint32_t mat = default_material;
    if (prim.material >= 0) {
        if (size_t(prim.material) >= model_.materials.size())
            fail(where + " refers to material " + std::to_string(prim.material) + ", which does not exist");
        mat = uint32_t(prim.material);
    } else if (prim.material != -1) {
        fail(where + " has an invalid material index " + std::to_string(prim.material));
    }

    const int mode = prim.mode == -1 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
    if (mode < TINYGLTF_MODE_POINTS || mode > TINYGLTF_MODE_TRIANGLE_FAN)
        fail(where + " has an unknown mode " + std::to_string(prim.mode));
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
        static const char* const names[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP"};
        warn(where + " is " + names[mode] + ", skipped (only triangles have a surface to hit)");
        return;
    }

    auto pos_it = prim.attributes.find("POSITION");
    if (pos_it == prim.attributes.end()) {  // nothing to draw (the spec says skip it)
        warn(where + " has no POSITION attribute, skipped");
        return;
    }
    const int pos_acc = pos_it->second;
    std::vector<glm::vec3> pos = read_positions(pos_acc, world);

    std::vector<uint32_t> idx;
    size_t n;
    if (prim.indices >= 0) {
        idx = read_indices(prim.indices, pos.size());
        n = idx.size();
    } else if (prim.indices != -1) {
        fail(where + " has an invalid indices accessor " + std::to_string(prim.indices));
    } else {
        n = pos.size();
    }
    auto at = [&](size_t i) -> const glm::vec3& { return pos[prim.indices >= 0 ? size_t(idx[i]) : i]; };

    size_t tris = 0;
    if (mode == TINYGLTF_MODE_TRIANGLES) {
        if (n % 3 != 0)
            fail(where + " has " + std::to_string(n) + (prim.indices >= 0 ? " indices" : " vertices") +
                 ", not a multiple of 3");
        tris = n / 3;
    } else {
        tris = n >= 3 ? n - 2 : 0;
    }
    if (tris > kMaxTriangles - scene.soup.triangles.size())
        fail("more than " + std::to_string(kMaxTriangles) + " triangles");
    scene.soup.triangles.reserve(scene.soup.triangles.size() + tris);
    scene.soup.material.reserve(scene.soup.material.size() + tris);

    // A triangle with an unusable vertex (see read_positions) is dropped and counted.
    size_t dropped = 0;
    size_t first_bad = 0;
    auto add = [&](size_t a, size_t b, size_t c) {
        const glm::vec3 &pa = at(a), &pb = at(b), &pc = at(c);
        if (std::isnan(pa.x) || std::isnan(pb.x) || std::isnan(pc.x)) {
            if (dropped++ == 0) first_bad = std::isnan(pa.x) ? a : std::isnan(pb.x) ? b : c;
            return;
        }
        scene.soup.add(pa, pb, pc, mat);
    };
    if (mode == TINYGLTF_MODE_TRIANGLES) {
        for (size_t t = 0; t < tris; ++t) add(3 * t, 3 * t + 1, 3 * t + 2);
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        // glTF: p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}, keeping the winding consistent.
        for (size_t t = 0; t < tris; ++t) {
            if (t % 2 == 0) add(t, t + 1, t + 2);
            else add(t, t + 2, t + 1);
        }
    } else {  // fan
        for (size_t t = 0; t < tris; ++t) add(0, t + 1, t + 2);
    }
    if (dropped > 0) {
        const size_t vertex = prim.indices >= 0 ? size_t(idx[first_bad]) : first_bad;
        warn(where + ": " + std::to_string(dropped) + " of " + std::to_string(tris) +
             " triangles dropped, their vertices NaN, infinite or beyond 1e18 after the node transform (first: vertex " +
             std::to_string(vertex) + " of accessor " + std::to_string(pos_acc) + ")");
        scene.dropped_triangles += dropped;
    }
}

void Loader::walk(Scene& scene, uint32_t default_material) {
    if (model_.scenes.empty()) fail("no scenes");
    int si = model_.defaultScene >= 0 ? model_.defaultScene : 0;
    if (size_t(si) >= model_.scenes.size())
        fail("default scene " + std::to_string(si) + " does not exist (" + std::to_string(model_.scenes.size()) +
             " scenes)");
    const tinygltf::Scene& sc = model_.scenes[size_t(si)];

    struct Item {
        int node;
        glm::dmat4 parent;
        size_t depth;
    };
    std::vector<char> seen(model_.nodes.size(), 0);
    std::vector<Item> stack;
    auto push_all = [&](const std::vector<int>& list, const glm::dmat4& parent, size_t depth, const std::string& owner) {
        for (auto it = list.rbegin(); it != list.rend(); ++it) {  // reversed so they pop in listed order
            const int n = *it;
            if (n < 0 || size_t(n) >= model_.nodes.size())
                fail(owner + " refers to node " + std::to_string(n) + ", which does not exist (" +
                     std::to_string(model_.nodes.size()) + " nodes)");
            stack.push_back(Item{n, parent, depth});
        }
    };
    push_all(sc.nodes, glm::dmat4(1.0), 1, "scene " + std::to_string(si));

    while (!stack.empty()) {
        Item item = stack.back();
        stack.pop_back();
        const int n = item.node;
        const std::string where = "node " + std::to_string(n);
        if (seen[size_t(n)]) fail(where + " is reached more than once (the node hierarchy has a cycle or a shared node)");
        seen[size_t(n)] = 1;
        if (item.depth > kMaxNodeDepth) fail("node hierarchy deeper than " + std::to_string(kMaxNodeDepth) + " levels");

        const tinygltf::Node& node = model_.nodes[size_t(n)];
        const glm::dmat4 world = item.parent * local_transform(n);

        if (node.mesh >= 0 || node.mesh < -1) {
            if (node.mesh < 0 || size_t(node.mesh) >= model_.meshes.size())
                fail(where + " refers to mesh " + std::to_string(node.mesh) + ", which does not exist");
            const tinygltf::Mesh& mesh = model_.meshes[size_t(node.mesh)];
            for (size_t p = 0; p < mesh.primitives.size(); ++p)
                add_primitive(scene, node.mesh, p, mesh.primitives[p], world, default_material);
        }

        if (node.camera >= 0 || node.camera < -1) {
            if (node.camera < 0 || size_t(node.camera) >= model_.cameras.size())
                fail(where + " refers to camera " + std::to_string(node.camera) + ", which does not exist");
            const tinygltf::Camera& cam = model_.cameras[size_t(node.camera)];
            if (!scene.camera && cam.type == "perspective") {
                Camera c;
                glm::dvec4 eye = world * glm::dvec4(0, 0, 0, 1);
                glm::dvec3 fwd = glm::dvec3(world * glm::dvec4(0, 0, -1, 0));
                glm::dvec3 up = glm::dvec3(world * glm::dvec4(0, 1, 0, 0));
                double fl = glm::length(fwd);
                if (!std::isfinite(fl) || fl < 1e-12) fail(where + " camera has a degenerate transform");
                fwd /= fl;
                up -= glm::dot(up, fwd) * fwd;
                double ul = glm::length(up);
                if (!std::isfinite(ul) || ul < 1e-12) fail(where + " camera has a degenerate transform");
                up /= ul;
                const double yfov = cam.perspective.yfov;
                if (!std::isfinite(yfov) || yfov <= 0.0 || yfov >= 3.14159265358979)
                    fail("camera " + std::to_string(node.camera) + " has an invalid yfov " + std::to_string(yfov));
                c.eye = glm::vec3(eye);
                c.forward = glm::vec3(fwd);
                c.up = glm::vec3(up);
                c.yfov = float(yfov);
                if (!std::isfinite(c.eye.x) || !std::isfinite(c.eye.y) || !std::isfinite(c.eye.z))
                    fail(where + " camera position is not finite");
                scene.camera = c;
            }
        }

        check_extension_is_object(node.extensions, node.extensions_json_string, "KHR_lights_punctual", where);
        if (node.extensions.count("KHR_lights_punctual")) add_light(scene, n, node, world);

        push_all(node.children, world, item.depth + 1, where);
    }
}

// tinygltf skips, without a word, an extension whose value is not a JSON
// object; `raw` (the object's "extensions" as written) still shows it.
void Loader::check_extension_is_object(const tinygltf::ExtensionMap& extensions, const std::string& raw,
                                       const char* name, const std::string& where) const {
    if (extensions.count(name) == 0 && raw_member(raw, name))
        fail(where + " has a " + name + " extension that is not a JSON object");
}

// The light a node carries (KHR_lights_punctual), placed by the node's world
// transform: at its origin, shining down its -z axis.
void Loader::add_light(Scene& scene, int n, const tinygltf::Node& node, const glm::dmat4& world) const {
    const std::string where = "node " + std::to_string(n);
    const tinygltf::Value& ext = node.extensions.at("KHR_lights_punctual");
    if (!ext.Has("light")) fail(where + " has KHR_lights_punctual without a light index");
    const tinygltf::Value& ref = ext.Get("light");
    if (!ref.IsInt()) fail(where + " KHR_lights_punctual light index is not an integer");
    const int li = ref.GetNumberAsInt();
    // tinygltf truncates integers to int: compare with what the file says.
    std::string written = std::to_string(li);
    if (auto raw_ext = raw_member(node.extensions_json_string, "KHR_lights_punctual"))
        if (auto raw_ref = raw_member(*raw_ext, "light")) written = *raw_ref;
    if (lights_.empty())
        fail(where + " refers to light " + written + ", but the file has no KHR_lights_punctual lights");
    if (li < 0 || size_t(li) >= lights_.size() || written != std::to_string(li))
        fail(where + " refers to light " + written + ", which does not exist (" + std::to_string(lights_.size()) +
             " lights)");

    Light light = lights_[size_t(li)];
    const std::string lwhere = "light " + std::to_string(li) + " (node " + std::to_string(n) + ")";
    const glm::dvec3 p = glm::dvec3(world * glm::dvec4(0, 0, 0, 1));
    light.position = glm::vec3(p);
    if (!std::isfinite(light.position.x) || !std::isfinite(light.position.y) || !std::isfinite(light.position.z))
        fail(lwhere + " has a non-finite position");
    glm::dvec3 d = glm::dvec3(world * glm::dvec4(0, 0, -1, 0));
    const double m = std::max({std::fabs(d.x), std::fabs(d.y), std::fabs(d.z)});
    if (std::isfinite(m) && m > 0.0) {
        d /= m;  // scaled first so that the length cannot overflow or underflow
        light.direction = glm::vec3(d / glm::length(d));
    } else if (light.type != Light::Type::Point) {
        fail(lwhere + " has no direction (its node transform maps -z to a zero or non-finite vector)");
    }
    // A point light has no use for a direction: under a degenerate transform it keeps the default.
    scene.lights.push_back(std::move(light));
}

// KHR_lights_punctual's top-level list, checked and converted (nodes place
// the lights). tinygltf requires only a string type (and a "spot" object for
// spot lights); any other member of the wrong JSON type it skips silently,
// leaving the default, so the members are checked here on the Value tree it
// keeps of the extension.
void Loader::build_lights() {
    const tinygltf::Value* raw_lights = nullptr;
    auto ext = model_.extensions.find("KHR_lights_punctual");
    if (ext != model_.extensions.end() && ext->second.Has("lights")) {
        const tinygltf::Value& list = ext->second.Get("lights");
        if (!list.IsArray()) fail("KHR_lights_punctual lights is not an array");
        if (list.ArrayLen() == model_.lights.size()) raw_lights = &list;  // tinygltf made one light per entry
    }
    constexpr double kHalfPi = 1.5707963267948966;
    lights_.reserve(model_.lights.size());
    for (size_t i = 0; i < model_.lights.size(); ++i) {
        const tinygltf::Light& gl = model_.lights[i];
        const std::string where = "light " + std::to_string(i);
        const tinygltf::Value* raw = raw_lights ? &raw_lights->Get(int(i)) : nullptr;
        if (raw && !raw->IsObject()) raw = nullptr;
        auto number_or_absent = [&](const tinygltf::Value* obj, const char* key, const std::string& what) {
            if (obj && obj->Has(key) && !obj->Get(key).IsNumber()) fail(where + " " + what + " is not a number");
        };

        Light light;
        light.name = gl.name;
        if (raw && raw->Has("name") && !raw->Get("name").IsString()) fail(where + " name is not a string");
        if (gl.type == "point") light.type = Light::Type::Point;
        else if (gl.type == "spot") light.type = Light::Type::Spot;
        else if (gl.type == "directional") light.type = Light::Type::Directional;
        else
            fail(where + " has an unknown type \"" + gl.type.substr(0, 40) + "\" (expected point, spot or directional)");

        if (raw && raw->Has("color") && !is_number3(raw->Get("color"))) fail(where + " color is not an array of 3 numbers");
        if (!gl.color.empty()) {
            if (gl.color.size() != 3) fail(where + " color has " + std::to_string(gl.color.size()) + " values, not 3");
            for (double c : gl.color)
                if (!finite_float(c) || c < 0.0)
                    fail(where + " has an invalid color component " + number_text(c) + " (must be finite and >= 0)");
            light.color = glm::vec3(float(gl.color[0]), float(gl.color[1]), float(gl.color[2]));
        }

        number_or_absent(raw, "intensity", "intensity");
        if (!finite_float(gl.intensity) || gl.intensity < 0.0)
            fail(where + " has an invalid intensity " + number_text(gl.intensity) + " (must be finite and >= 0)");
        light.intensity = float(gl.intensity);

        // tinygltf's range is 0 when absent; a range written as 0 is invalid.
        number_or_absent(raw, "range", "range");
        const bool has_range = (raw && raw->Has("range")) || gl.range != 0.0;
        if (has_range && !(finite_float(gl.range) && gl.range > 0.0))
            fail(where + " has an invalid range " + number_text(gl.range) + " (must be finite and > 0)");
        light.range = has_range ? float(gl.range) : 0.0f;

        if (light.type == Light::Type::Spot) {
            const tinygltf::Value* spot = raw && raw->Get("spot").IsObject() ? &raw->Get("spot") : nullptr;
            number_or_absent(spot, "innerConeAngle", "spot innerConeAngle");
            number_or_absent(spot, "outerConeAngle", "spot outerConeAngle");
            const double inner = gl.spot.innerConeAngle, outer = gl.spot.outerConeAngle;
            if (!(std::isfinite(inner) && std::isfinite(outer) && inner >= 0.0 && inner < outer && outer <= kHalfPi))
                fail(where + " has invalid spot cone angles (inner " + number_text(inner) + ", outer " +
                     number_text(outer) + "; need 0 <= inner < outer <= pi/2)");
            light.inner_cone = float(inner);
            light.outer_cone = float(outer);
        }
        lights_.push_back(std::move(light));
    }
}

// canopy shades with material factors only: textures are never sampled, so a
// broken texture reference is a warning, not an error.
void Loader::check_textures() {
    auto check = [&](int index, const std::string& where, const char* slot) {
        if (index == -1) return;
        if (index < 0 || size_t(index) >= model_.textures.size()) {
            warn(where + " " + slot + " refers to texture " + std::to_string(index) + ", which does not exist (" +
                 std::to_string(model_.textures.size()) + " textures); ignored");
            return;
        }
        const tinygltf::Texture& tex = model_.textures[size_t(index)];
        if (tex.source != -1 && (tex.source < 0 || size_t(tex.source) >= model_.images.size()))
            warn("texture " + std::to_string(index) + " refers to image " + std::to_string(tex.source) +
                 ", which does not exist (" + std::to_string(model_.images.size()) + " images); ignored");
    };
    for (size_t i = 0; i < model_.materials.size(); ++i) {
        const tinygltf::Material& m = model_.materials[i];
        const std::string where = "material " + std::to_string(i);
        check(m.pbrMetallicRoughness.baseColorTexture.index, where, "baseColorTexture");
        check(m.pbrMetallicRoughness.metallicRoughnessTexture.index, where, "metallicRoughnessTexture");
        check(m.normalTexture.index, where, "normalTexture");
        check(m.occlusionTexture.index, where, "occlusionTexture");
        check(m.emissiveTexture.index, where, "emissiveTexture");
    }
}

void Loader::build_materials(Scene& scene) {
    scene.materials.reserve(model_.materials.size() + 1);
    for (size_t i = 0; i < model_.materials.size(); ++i) {
        const tinygltf::Material& gm = model_.materials[i];
        const std::string where = "material " + std::to_string(i);
        Material m;
        m.name = gm.name;
        const auto& pbr = gm.pbrMetallicRoughness;
        // glTF factors lie in [0, 1]: one that is not a finite float is an
        // error, one outside the range is clamped with a warning.
        auto unit = [&](double v, const std::string& what) {
            if (!finite_float(v)) fail(where + " has an invalid " + what + " " + number_text(v) + " (not a finite float)");
            if (v < 0.0 || v > 1.0) {
                warn(where + " " + what + " " + number_text(v) + " is outside [0, 1]; clamped");
                v = std::clamp(v, 0.0, 1.0);
            }
            return float(v);
        };
        if (pbr.baseColorFactor.size() != 4) fail(where + " has an invalid baseColorFactor (not 4 numbers)");
        for (int k = 0; k < 4; ++k) m.base_color[k] = unit(pbr.baseColorFactor[size_t(k)], "baseColorFactor component");
        m.metallic = unit(pbr.metallicFactor, "metallicFactor");
        m.roughness = unit(pbr.roughnessFactor, "roughnessFactor");
        if (!gm.emissiveFactor.empty()) {
            if (gm.emissiveFactor.size() != 3) fail(where + " has an invalid emissiveFactor (not 3 numbers)");
            for (int k = 0; k < 3; ++k) m.emissive[k] = unit(gm.emissiveFactor[size_t(k)], "emissiveFactor component");
        }
        for (const char* name : {"KHR_materials_emissive_strength", "KHR_materials_specular", "KHR_materials_ior"})
            check_extension_is_object(gm.extensions, gm.extensions_json_string, name, where);
        auto ext = gm.extensions.find("KHR_materials_emissive_strength");
        if (ext != gm.extensions.end() && ext->second.IsObject() && ext->second.Has("emissiveStrength")) {
            const tinygltf::Value& s = ext->second.Get("emissiveStrength");
            if (!s.IsNumber() || !finite_float(s.GetNumberAsDouble()) || s.GetNumberAsDouble() < 0.0)
                fail(where + " has an invalid emissiveStrength");
            m.emissive *= float(s.GetNumberAsDouble());  // finite: factors are at most 1
        }
        ext = gm.extensions.find("KHR_materials_specular");
        if (ext != gm.extensions.end()) {
            const tinygltf::Value& spec = ext->second;
            if (spec.Has("specularFactor")) {
                const tinygltf::Value& f = spec.Get("specularFactor");
                const double v = f.IsNumber() ? f.GetNumberAsDouble() : -1.0;
                if (!(std::isfinite(v) && v >= 0.0 && v <= 1.0))
                    fail(where + " has an invalid specularFactor (must be a number in [0, 1])");
                m.specular = float(v);
            }
            if (spec.Has("specularColorFactor")) {
                const tinygltf::Value& c = spec.Get("specularColorFactor");
                if (!is_number3(c)) fail(where + " specularColorFactor is not an array of 3 numbers");
                for (int k = 0; k < 3; ++k) {
                    const double v = c.Get(k).GetNumberAsDouble();
                    if (!finite_float(v) || v < 0.0)
                        fail(where + " has an invalid specularColorFactor component " + number_text(v) +
                             " (must be finite and >= 0)");
                    m.specular_color[k] = float(v);
                }
            }
        }
        ext = gm.extensions.find("KHR_materials_ior");
        if (ext != gm.extensions.end() && ext->second.Has("ior")) {
            // The extension allows ior >= 1, or exactly 0: a Fresnel term of 1 at
            // every angle (full weight to the specular layer, as a metal), meant for
            // the specular-glossiness workflow. 0 is stored as written.
            const tinygltf::Value& f = ext->second.Get("ior");
            if (!f.IsNumber()) fail(where + " ior is not a number");
            const double v = f.GetNumberAsDouble();
            if (!finite_float(v) || !(v == 0.0 || v >= 1.0))
                fail(where + " has an invalid ior " + number_text(v) + " (must be 0 or >= 1)");
            m.ior = float(v);
        }
        scene.materials.push_back(std::move(m));
    }
    Material def;
    def.name = "default";
    scene.materials.push_back(def);
}

Scene Loader::run() {
    parse();
    Scene scene;
    scene.name = label_;
    build_materials(scene);
    build_lights();
    check_textures();
    walk(scene, uint32_t(scene.materials.size() - 1));
    if (scene.soup.triangles.empty()) {
        if (scene.dropped_triangles > 0)
            fail("no usable triangles in the default scene (all " + std::to_string(scene.dropped_triangles) +
                 " have a NaN, infinite or out-of-range vertex)");
        fail("no triangles in the default scene");
    }
    scene.warnings = std::move(warnings_);
    return scene;
}

}  // namespace

Scene load_gltf(const std::filesystem::path& file) {
    Loader loader(file);
    return loader.run();
}

}  // namespace canopy
