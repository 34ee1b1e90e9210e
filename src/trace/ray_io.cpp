#include "trace/ray_io.h"

#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "scene/scene.h"
#include "util/input_file.h"
#include "util/output_file.h"

namespace canopy {
namespace {

static_assert(std::endian::native == std::endian::little, "the binary formats are read in place");

std::string read_file(const std::string& path, const char* what) {
    check_input_path(path, what);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}


// Reads records of `fields` numbers (floats; field `uint_field` an integer) per line.
template <class Record>
std::vector<Record> read_text(const std::string& path, const char* what, int fields, int uint_field) {
    std::istringstream in(read_file(path, what));
    std::vector<Record> out;
    std::string line;
    for (size_t number = 1; std::getline(in, line); ++number) {
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        float f[8];
        std::istringstream ls(line);
        for (int k = 0; k < fields; ++k) {
            std::string word;
            if (!(ls >> word))
                throw InputError(path + ": line " + std::to_string(number) + " has " + std::to_string(k) +
                                 " fields, expected " + std::to_string(fields));
            char* end = nullptr;
            errno = 0;
            if (k == uint_field) {
                unsigned long v = std::strtoul(word.c_str(), &end, 10);  // decimal, as written
                if (word[0] == '-' || *end || errno || v > 0xFFFFFFFFul)
                    throw InputError(path + ": line " + std::to_string(number) + ": '" + word + "' is not a uint32");
                uint32_t u = static_cast<uint32_t>(v);
                std::memcpy(&f[k], &u, 4);
            } else {
                f[k] = std::strtof(word.c_str(), &end);  // accepts inf and nan, which are legal rays
                if (end == word.c_str() || *end)
                    throw InputError(path + ": line " + std::to_string(number) + ": '" + word + "' is not a number");
            }
        }
        std::string extra;
        if (ls >> extra)
            throw InputError(path + ": line " + std::to_string(number) + " has more than " + std::to_string(fields) +
                             " fields");
        Record r;
        std::memcpy(&r, f, sizeof r);
        out.push_back(r);
    }
    return out;
}

template <class Record>
std::vector<Record> read_binary(const std::string& path, const char* what, const char* record) {
    const std::string bytes = read_file(path, what);
    if (bytes.size() % sizeof(Record) != 0)
        throw InputError(path + ": size " + std::to_string(bytes.size()) + " bytes is not a multiple of " +
                         std::to_string(sizeof(Record)) + " (one " + record + ")");
    std::vector<Record> out(bytes.size() / sizeof(Record));
    if (!bytes.empty()) std::memcpy(out.data(), bytes.data(), bytes.size());  // (an empty vector's data() may be null)
    return out;
}

template <class Record>
std::string to_binary(const std::vector<Record>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(Record));
}

std::string num(float f) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", f);  // round-trips every float
    return buf;
}

}  // namespace

// Ray fields in file order are ox oy oz dx dy dz tmin tmax; in memory (GpuRay)
// origin, tmin, dir, tmax. So the file records are reordered here.
struct FileRay { float ox, oy, oz, dx, dy, dz, tmin, tmax; };
static_assert(sizeof(FileRay) == 32);

static Ray from_file(const FileRay& f) { return Ray{{f.ox, f.oy, f.oz}, f.tmin, {f.dx, f.dy, f.dz}, f.tmax}; }
static FileRay to_file(const Ray& r) {
    return FileRay{r.origin.x, r.origin.y, r.origin.z, r.dir.x, r.dir.y, r.dir.z, r.tmin, r.tmax};
}

std::vector<Ray> read_rays(const std::string& path, bool text) {
    std::vector<FileRay> f =
        text ? read_text<FileRay>(path, "ray", 8, -1) : read_binary<FileRay>(path, "ray", "ray is 32 bytes");
    std::vector<Ray> rays;
    rays.reserve(f.size());
    for (const FileRay& r : f) rays.push_back(from_file(r));
    return rays;
}

void write_rays(const std::string& path, const std::vector<Ray>& rays, bool text) {
    std::vector<FileRay> f;
    f.reserve(rays.size());
    for (const Ray& r : rays) f.push_back(to_file(r));
    if (!text) return write_file_atomically(path, to_binary(f));
    std::string s;
    for (const FileRay& r : f)
        s += num(r.ox) + ' ' + num(r.oy) + ' ' + num(r.oz) + ' ' + num(r.dx) + ' ' + num(r.dy) + ' ' + num(r.dz) +
             ' ' + num(r.tmin) + ' ' + num(r.tmax) + '\n';
    write_file_atomically(path, s);
}

std::vector<Hit> read_hits(const std::string& path, bool text) {
    return text ? read_text<Hit>(path, "hit", 4, 1) : read_binary<Hit>(path, "hit", "hit is 16 bytes");
}

void write_hits(const std::string& path, const std::vector<Hit>& hits, bool text) {
    if (!text) return write_file_atomically(path, to_binary(hits));
    std::string s;
    for (const Hit& h : hits)
        s += num(h.t) + ' ' + std::to_string(h.triangle) + ' ' + num(h.u) + ' ' + num(h.v) + '\n';
    write_file_atomically(path, s);
}

}  // namespace canopy
