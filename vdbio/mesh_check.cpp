// checkMeshFile: see mesh_check.h. One strict reader per format, of the grammar
// OpenMesh 9's readers parse (OpenMesh/Core/IO/reader/*.cc), over the whole file.
#include "vdbio/mesh_check.h"

#include "core/base/errors.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>
#include <vector>

namespace dmap {
namespace {

using Sv = std::string_view;

std::string readAll(const std::filesystem::path& name, const std::filesystem::path& file) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(file, ec);
    if (ec) throw UserError(name.string() + ": cannot read the file size");
    checkMemoryBudget(double(size), name.string() + ": reading a mesh file of " + formatBytes(double(size)),
                      "use a smaller mesh or raise DMAP_MEMORY_LIMIT_MB");
    std::ifstream is(file, std::ios::binary);
    std::string s(size, '\0');
    is.read(s.data(), std::streamsize(size));
    if (!is || size_t(is.gcount()) != size) throw UserError(name.string() + ": cannot read the file");
    return s;
}

class Checker {
public:
    Checker(const std::filesystem::path& name, const std::string& data, const char* format)
        : name_(name), data_(data), format_(format) {}

    [[noreturn]] void fail(const std::string& what) const {
        throw UserError(name_.string() + ": " + where() + what);
    }
    std::string where() const { return line_ ? "line " + std::to_string(line_) + ": " : ""; }
    void setLine(size_t l) { line_ = l; }

    /// A finite coordinate of at most kMaxMeshCoordinate.
    void coordinate(double v, const std::string& vertex) const {
        if (!std::isfinite(v))
            fail("vertex " + vertex + " has a non-finite coordinate; every coordinate must be a finite number");
        if (std::abs(v) > kMaxMeshCoordinate) {
            std::ostringstream s;
            s << "vertex " << vertex << " has the coordinate " << v << "; coordinates must be at most " << kMaxMeshCoordinate
              << " in magnitude";
            fail(s.str());
        }
    }
    bool number(Sv tok, double& v) const {
        if (tok.empty() || tok.size() > 64) return false;
        char buf[65];
        std::memcpy(buf, tok.data(), tok.size());
        buf[tok.size()] = '\0';
        char* end = nullptr;
        v = std::strtod(buf, &end);
        return end == buf + tok.size();
    }
    double needNumber(Sv tok, const char* what) const {
        double v;
        if (!number(tok, v)) fail(std::string(what) + " \"" + std::string(tok.substr(0, 40)) + "\" is not a number");
        return v;
    }
    bool integer(Sv tok, int64_t& v) const {
        if (tok.empty() || tok.size() > 19) return false;
        char buf[21];
        std::memcpy(buf, tok.data(), tok.size());
        buf[tok.size()] = '\0';
        char* end = nullptr;
        v = std::strtoll(buf, &end, 10);
        return end == buf + tok.size();
    }
    int64_t needCount(Sv tok, const char* what, int64_t max) const {
        int64_t v;
        if (!integer(tok, v) || v < 0) fail(std::string(what) + " \"" + std::string(tok.substr(0, 40)) + "\" is not a count");
        if (v > max)
            fail(std::string(what) + " " + std::to_string(v) + " is more than a file of " + std::to_string(data_.size()) +
                 " bytes can hold");
        return v;
    }

    const std::filesystem::path& name_;
    const std::string& data_;
    const char* format_;

private:
    size_t line_ = 0;
};

/// Whitespace-separated tokens of one line.
void tokens(Sv line, std::vector<Sv>& out) {
    out.clear();
    size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\f' || line[i] == '\v')) ++i;
        const size_t b = i;
        while (i < line.size() && !(line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\f' || line[i] == '\v')) ++i;
        if (i > b) out.push_back(line.substr(b, i - b));
    }
}

/// Lines of a text file, with their numbers (from 1).
class Lines {
public:
    explicit Lines(const std::string& s) : s_(s) {}
    bool next(Sv& line) {
        if (pos_ >= s_.size()) return false;
        const size_t e = s_.find('\n', pos_);
        const size_t end = e == std::string::npos ? s_.size() : e;
        line = Sv(s_).substr(pos_, end - pos_);
        pos_ = end + 1;
        ++number_;
        return true;
    }
    size_t number() const { return number_; }
    size_t pos() const { return pos_; }

private:
    const std::string& s_;
    size_t pos_ = 0, number_ = 0;
};

MeshDeclared checkObj(Checker& c) {
    MeshDeclared d;
    d.faces = 0;
    int64_t nv = 0, nt = 0, nn = 0;
    Lines lines(c.data_);
    Sv line;
    std::vector<Sv> t;
    // A face reference v, v/t, v//n or v/t/n; negative indices count back from the last.
    auto ref = [&](Sv tok, Sv part, int64_t count, const char* what) {
        int64_t i;
        if (!c.integer(part, i) || i == 0)
            c.fail("face vertex \"" + std::string(tok.substr(0, 40)) + "\" is not v, v/t, v//n or v/t/n with indices from 1");
        const int64_t k = i < 0 ? count + i + 1 : i;
        if (k < 1 || k > count)
            c.fail(std::string("face ") + what + " index " + std::to_string(i) + " is out of range (" + std::to_string(count) +
                   " " + what + (count == 1 ? "" : "s") + " so far)");
    };
    while (lines.next(line)) {
        c.setLine(lines.number());
        tokens(line, t);
        if (t.empty() || t[0][0] == '#') continue;
        const Sv k = t[0];
        if (k == "v") {
            if (t.size() < 4 || t.size() > 8) c.fail("a vertex needs x y z (and optional w or r g b)");
            for (size_t i = 1; i < t.size(); ++i) {
                const double v = c.needNumber(t[i], "vertex coordinate");
                if (i <= 3) c.coordinate(v, std::to_string(nv + 1) + " \"" + std::string(line.substr(0, 80)) + "\"");
                else if (!std::isfinite(v)) c.coordinate(v, std::to_string(nv + 1));
            }
            ++nv;
        } else if (k == "vt") {
            if (t.size() < 2 || t.size() > 4) c.fail("a texture coordinate needs 1 to 3 numbers");
            for (size_t i = 1; i < t.size(); ++i) c.needNumber(t[i], "texture coordinate");
            ++nt;
        } else if (k == "vn") {
            if (t.size() != 4) c.fail("a normal needs 3 numbers");
            for (size_t i = 1; i < t.size(); ++i) c.needNumber(t[i], "normal");
            ++nn;
        } else if (k == "f") {
            if (t.size() < 4) c.fail("a face needs 3 vertices or more");
            for (size_t i = 1; i < t.size(); ++i) {
                const Sv tok = t[i];
                const size_t s1 = tok.find('/');
                ref(tok, tok.substr(0, s1), nv, "vertex");
                if (s1 == Sv::npos) continue;
                const size_t s2 = tok.find('/', s1 + 1);
                const Sv tex = tok.substr(s1 + 1, s2 == Sv::npos ? Sv::npos : s2 - s1 - 1);
                if (!tex.empty()) ref(tok, tex, nt, "texture coordinate");
                else if (s2 == Sv::npos) c.fail("face vertex \"" + std::string(tok.substr(0, 40)) + "\" ends in a slash");
                if (s2 == Sv::npos) continue;
                ref(tok, tok.substr(s2 + 1), nn, "normal");
            }
            ++d.faces;
        }
        // Other statements (o, g, s, usemtl, mtllib, l, ...) carry no geometry OpenMesh reads here.
    }
    return d;
}

MeshDeclared checkOff(Checker& c) {
    MeshDeclared d;
    Lines lines(c.data_);
    Sv line;
    std::vector<Sv> t, all;
    // Meaningful lines (comments and blank lines dropped), with their numbers.
    std::vector<std::pair<size_t, Sv>> content;
    while (lines.next(line)) {
        const size_t h = line.find('#');
        const Sv body = h == Sv::npos ? line : line.substr(0, h);
        tokens(body, t);
        if (!t.empty()) content.emplace_back(lines.number(), body);
    }
    if (content.empty()) c.fail("no OFF header");
    size_t at = 0;
    c.setLine(content[0].first);
    tokens(content[0].second, t);
    if (t[0] != "OFF") {
        if (t[0].find("OFF") != Sv::npos && t[0].size() <= 6)
            c.fail("header \"" + std::string(t[0]) + "\": dmap reads plain ASCII OFF (\"OFF\", then the counts, vertices and faces)");
        c.fail("no OFF header (the file must start with \"OFF\")");
    }
    std::vector<Sv> counts(t.begin() + 1, t.end());
    if (counts.empty()) {
        if (++at >= content.size()) c.fail("no vertex and face counts after the header");
        c.setLine(content[at].first);
        tokens(content[at].second, counts);
    }
    if (counts.size() != 3) c.fail("the counts line needs three numbers: vertices faces edges");
    const int64_t maxCount = int64_t(c.data_.size() / 6); // a vertex line "0 0 0\n" and a face line are 6 bytes or more
    const int64_t nv = c.needCount(counts[0], "vertex count", maxCount);
    const int64_t nf = c.needCount(counts[1], "face count", maxCount);
    c.needCount(counts[2], "edge count", std::numeric_limits<int64_t>::max());
    if (content.size() - at - 1 < size_t(nv + nf))
        c.fail("the header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) + " faces but the file has " +
               std::to_string(content.size() - at - 1) + " lines after it");
    for (int64_t i = 0; i < nv; ++i) {
        const auto& [no, body] = content[++at];
        c.setLine(no);
        tokens(body, t);
        if (t.size() != 3) c.fail("vertex " + std::to_string(i) + " needs exactly x y z");
        for (const Sv tok : t) c.coordinate(c.needNumber(tok, "vertex coordinate"), std::to_string(i) + " \"" + std::string(body.substr(0, 80)) + "\"");
    }
    for (int64_t i = 0; i < nf; ++i) {
        const auto& [no, body] = content[++at];
        c.setLine(no);
        tokens(body, t);
        int64_t n = 0;
        if (t.empty() || !c.integer(t[0], n) || n < 3 || n > 1 << 20 || t.size() != size_t(n) + 1)
            c.fail("face " + std::to_string(i) + " needs its vertex count (3 or more) and exactly that many indices");
        for (size_t k = 1; k < t.size(); ++k) {
            int64_t v;
            if (!c.integer(t[k], v) || v < 0 || v >= nv)
                c.fail("face " + std::to_string(i) + " vertex index \"" + std::string(t[k].substr(0, 40)) + "\" is out of range (the file has " +
                       std::to_string(nv) + " vertices)");
        }
    }
    d.faces = nf;
    return d;
}

MeshDeclared checkStl(Checker& c) {
    const std::string& s = c.data_;
    MeshDeclared d;
    uint32_t n = 0;
    if (s.size() >= 84) std::memcpy(&n, s.data() + 80, 4);
    if (s.size() >= 84 && 84 + 50 * uint64_t(n) == s.size()) { // binary (the size check of mesh_io.cpp chose it)
        for (uint32_t i = 0; i < n; ++i) {
            float v[9];
            std::memcpy(v, s.data() + 84 + 50 * size_t(i) + 12, sizeof v);
            for (int k = 0; k < 9; ++k) {
                if (std::isfinite(v[k]) && std::abs(v[k]) <= kMaxMeshCoordinate) continue;
                c.coordinate(v[k], std::to_string(k / 3) + " of triangle " + std::to_string(i));
            }
        }
        d.faces = n;
        return d;
    }
    // ASCII: solid [name], then facets of three vertices, then endsolid.
    Lines lines(s);
    Sv line;
    std::vector<Sv> t;
    enum { Solid, Facet, Loop, Vertex, EndLoop, EndFacet, Done } want = Solid;
    int vertices = 0;
    d.faces = 0;
    while (lines.next(line)) {
        c.setLine(lines.number());
        tokens(line, t);
        if (t.empty()) continue;
        const Sv k = t[0];
        switch (want) {
        case Solid:
            if (k != "solid") c.fail("an ASCII STL starts with \"solid\"");
            want = Facet;
            break;
        case Facet:
            if (k == "endsolid") {
                want = Done;
                break;
            }
            if (k != "facet" || t.size() != 5 || t[1] != "normal") c.fail("\"facet normal nx ny nz\" or \"endsolid\" expected");
            for (int i = 2; i < 5; ++i) c.needNumber(t[size_t(i)], "normal");
            want = Loop;
            break;
        case Loop:
            if (k != "outer" || t.size() != 2 || t[1] != "loop") c.fail("\"outer loop\" expected");
            want = Vertex;
            vertices = 0;
            break;
        case Vertex:
            if (k != "vertex" || t.size() != 4) c.fail("\"vertex x y z\" expected");
            for (int i = 1; i < 4; ++i)
                c.coordinate(c.needNumber(t[size_t(i)], "vertex coordinate"),
                             std::to_string(vertices) + " of facet " + std::to_string(d.faces) + " \"" + std::string(line.substr(0, 80)) + "\"");
            if (++vertices == 3) want = EndLoop;
            break;
        case EndLoop:
            if (k != "endloop") c.fail("\"endloop\" expected after three vertices");
            want = EndFacet;
            break;
        case EndFacet:
            if (k != "endfacet") c.fail("\"endfacet\" expected");
            ++d.faces;
            want = Facet;
            break;
        case Done:
            c.fail("text after \"endsolid\"");
        }
    }
    if (want != Done) c.fail("the file ends inside a facet or before \"endsolid\"");
    return d;
}

// ------------------------------------------------------------------------ PLY

struct PlyProperty {
    std::string name;
    int type = 0;      ///< bytes of a scalar (or of the list's items)
    bool isFloat = false, isSigned = false; ///< of a scalar, or of a list's items
    bool list = false;
    int countType = 0; ///< bytes of a list's count
};
struct PlyElement {
    std::string name;
    int64_t count = 0;
    std::vector<PlyProperty> props;
};

/// A PLY scalar type name: its bytes, and whether it is floating point (0: unknown).
int plyType(Sv t, bool& isFloat) {
    static const struct { const char* name; int bytes; bool fp; } kTypes[] = {
        {"char", 1, false},   {"uchar", 1, false},  {"short", 2, false},  {"ushort", 2, false}, {"int", 4, false},
        {"uint", 4, false},   {"float", 4, true},   {"double", 8, true},  {"int8", 1, false},   {"uint8", 1, false},
        {"int16", 2, false},  {"uint16", 2, false}, {"int32", 4, false},  {"uint32", 4, false}, {"float32", 4, true},
        {"float64", 8, true}};
    for (const auto& k : kTypes)
        if (t == k.name) {
            isFloat = k.fp;
            return k.bytes;
        }
    return 0;
}

/// A binary scalar (file byte order `big`) as double.
double plyBinary(const uint8_t* p, int bytes, bool isFloat, bool big, bool isSigned) {
    uint8_t b[8];
    for (int i = 0; i < bytes; ++i) b[i] = big ? p[bytes - 1 - i] : p[i];
    if (isFloat) {
        if (bytes == 4) {
            float f;
            std::memcpy(&f, b, 4);
            return f;
        }
        double d;
        std::memcpy(&d, b, 8);
        return d;
    }
    uint64_t u = 0;
    for (int i = bytes - 1; i >= 0; --i) u = (u << 8) | b[i];
    if (isSigned && bytes < 8 && (u >> (8 * bytes - 1)) & 1) return double(int64_t(u) - (int64_t(1) << (8 * bytes)));
    return double(u);
}

MeshDeclared checkPly(Checker& c) {
    const std::string& s = c.data_;
    Lines lines(s);
    Sv line;
    std::vector<Sv> t;
    std::vector<PlyElement> elements;
    std::string format;
    bool ended = false;
    while (lines.next(line)) {
        c.setLine(lines.number());
        tokens(line, t);
        if (lines.number() == 1) {
            if (t.size() != 1 || t[0] != "ply") c.fail("a PLY file starts with the line \"ply\"");
            continue;
        }
        if (t.empty()) c.fail("an empty line in the header");
        const Sv k = t[0];
        if (k == "comment" || k == "obj_info") continue;
        if (k == "format") {
            if (t.size() != 3 || (t[1] != "ascii" && t[1] != "binary_little_endian" && t[1] != "binary_big_endian") || t[2] != "1.0")
                c.fail("\"format ascii|binary_little_endian|binary_big_endian 1.0\" expected");
            format = std::string(t[1]);
        } else if (k == "element") {
            if (t.size() != 3) c.fail("\"element NAME COUNT\" expected");
            PlyElement e;
            e.name = std::string(t[1]);
            e.count = c.needCount(t[2], "element count", int64_t(s.size()));
            if (e.name != "vertex" && e.name != "face")
                c.fail("element \"" + e.name + "\": dmap reads PLY files of vertex and face elements only");
            for (const auto& o : elements)
                if (o.name == e.name) c.fail("a second \"" + e.name + "\" element");
            elements.push_back(e);
        } else if (k == "property") {
            if (elements.empty()) c.fail("a property before any element");
            PlyProperty p;
            if (t.size() == 5 && t[1] == "list") {
                bool cf = false;
                p.list = true;
                p.countType = plyType(t[2], cf);
                p.type = plyType(t[3], p.isFloat);
                p.isSigned = !p.isFloat && t[3][0] != 'u';
                if (!p.countType || cf || !p.type) c.fail("\"property list COUNT_TYPE ITEM_TYPE NAME\" with integer count type expected");
                p.name = std::string(t[4]);
            } else if (t.size() == 3) {
                p.type = plyType(t[1], p.isFloat);
                p.isSigned = !p.isFloat && t[1][0] != 'u';
                if (!p.type) c.fail("unknown property type \"" + std::string(t[1].substr(0, 40)) + "\"");
                p.name = std::string(t[2]);
            } else {
                c.fail("\"property TYPE NAME\" or \"property list COUNT_TYPE ITEM_TYPE NAME\" expected");
            }
            elements.back().props.push_back(p);
        } else if (k == "end_header") {
            if (t.size() != 1) c.fail("\"end_header\" expected alone on its line");
            ended = true;
            break;
        } else {
            c.fail("unknown header line \"" + std::string(line.substr(0, 60)) + "\"");
        }
    }
    if (!ended) c.fail("the header has no \"end_header\"");
    if (format.empty()) c.fail("the header has no \"format\" line");
    const PlyElement* vertex = nullptr;
    const PlyElement* face = nullptr;
    for (const auto& e : elements) (e.name == "vertex" ? vertex : face) = &e;
    if (!vertex) c.fail("no vertex element");
    int xyz[3] = {-1, -1, -1};
    for (size_t i = 0; i < vertex->props.size(); ++i) {
        const auto& p = vertex->props[i];
        if (p.list) c.fail("a list property in the vertex element");
        for (int a = 0; a < 3; ++a)
            if (p.name == std::string(1, char('x' + a))) xyz[a] = int(i);
    }
    if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) c.fail("the vertex element needs properties x, y and z");
    int indices = -1;
    if (face)
        for (size_t i = 0; i < face->props.size(); ++i)
            if (face->props[i].name == "vertex_indices" || face->props[i].name == "vertex_index") {
                if (!face->props[i].list || face->props[i].isFloat) c.fail("vertex_indices must be a list of integers");
                indices = int(i);
            }
    if (face && indices < 0) c.fail("the face element has no vertex_indices list");
    const int64_t nv = vertex->count;
    MeshDeclared d;
    d.faces = face ? face->count : 0;
    const size_t bodyAt = lines.pos();
    if (format == "ascii") {
        for (const auto& e : elements) {
            for (int64_t i = 0; i < e.count; ++i) {
                if (!lines.next(line)) c.fail("the file ends after " + std::to_string(i) + " of " + std::to_string(e.count) + " " + e.name + " lines");
                c.setLine(lines.number());
                tokens(line, t);
                size_t at = 0;
                for (size_t pi = 0; pi < e.props.size(); ++pi) {
                    const auto& p = e.props[pi];
                    int64_t n = 1;
                    if (p.list) {
                        if (at >= t.size() || !c.integer(t[at], n) || n < 0 || n > 1 << 20) c.fail(e.name + " " + std::to_string(i) + ": list count expected");
                        ++at;
                        if (&e == face && int(pi) == indices && n < 3) c.fail("face " + std::to_string(i) + " has fewer than 3 vertices");
                    }
                    for (int64_t k = 0; k < n; ++k, ++at) {
                        if (at >= t.size()) c.fail(e.name + " " + std::to_string(i) + " has fewer values than its properties");
                        const double v = c.needNumber(t[at], "value");
                        if (&e == vertex && (int(pi) == xyz[0] || int(pi) == xyz[1] || int(pi) == xyz[2]))
                            c.coordinate(v, std::to_string(i) + " \"" + std::string(line.substr(0, 80)) + "\"");
                        if (&e == face && int(pi) == indices && (v < 0 || v >= double(nv) || v != std::floor(v)))
                            c.fail("face " + std::to_string(i) + " refers to vertex index " + std::string(t[at].substr(0, 40)) +
                                   ", out of range (the file has " + std::to_string(nv) + " vertices)");
                    }
                }
                if (at != t.size()) c.fail(e.name + " " + std::to_string(i) + " has more values than its properties");
            }
        }
        return d;
    }
    c.setLine(0);
    const bool big = format == "binary_big_endian";
    const auto* p = reinterpret_cast<const uint8_t*>(s.data());
    size_t pos = bodyAt;
    auto need = [&](size_t n, const std::string& what) {
        if (n > s.size() - pos)
            c.fail("the file ends inside " + what + " (byte " + std::to_string(pos) + " of " + std::to_string(s.size()) + ")");
    };
    for (const auto& e : elements) {
        size_t fixed = 0;
        bool lists = false;
        for (const auto& q : e.props) {
            fixed += q.list ? size_t(q.countType) : size_t(q.type);
            lists |= q.list;
        }
        if (!lists && uint64_t(e.count) * fixed > s.size() - pos)
            c.fail("the header declares " + std::to_string(e.count) + " " + e.name + " records of " + std::to_string(fixed) +
                   " bytes, more than the file's remaining " + std::to_string(s.size() - pos) + " bytes");
        for (int64_t i = 0; i < e.count; ++i) {
            for (size_t pi = 0; pi < e.props.size(); ++pi) {
                const auto& q = e.props[pi];
                const std::string what = e.name + " " + std::to_string(i);
                if (!q.list) {
                    need(size_t(q.type), what);
                    if (&e == vertex && (int(pi) == xyz[0] || int(pi) == xyz[1] || int(pi) == xyz[2]))
                        c.coordinate(plyBinary(p + pos, q.type, q.isFloat, big, q.isSigned), std::to_string(i));
                    pos += size_t(q.type);
                    continue;
                }
                need(size_t(q.countType), what);
                const double n = plyBinary(p + pos, q.countType, false, big, false);
                pos += size_t(q.countType);
                if (n > double(1 << 20)) c.fail(what + " has a list of " + std::to_string(int64_t(n)) + " items");
                const bool isIndices = &e == face && int(pi) == indices;
                if (isIndices && n < 3) c.fail("face " + std::to_string(i) + " has fewer than 3 vertices");
                need(size_t(n) * size_t(q.type), what);
                if (isIndices)
                    for (size_t k = 0; k < size_t(n); ++k) {
                        const double v = plyBinary(p + pos + k * size_t(q.type), q.type, false, big, q.isSigned);
                        if (v < 0 || v >= double(nv))
                            c.fail("face " + std::to_string(i) + " refers to vertex index " + std::to_string(int64_t(v)) +
                                   ", out of range (the file has " + std::to_string(nv) + " vertices)");
                    }
                pos += size_t(n) * size_t(q.type);
            }
        }
    }
    return d;
}

// ------------------------------------------------------------------------- OM

MeshDeclared checkOm(Checker& c) {
    // OpenMesh's OMFormat::Header: "OM", mesh kind, version, then vertex, face
    // and edge counts (uint32 each), which its reader reserves as they stand.
    const std::string& s = c.data_;
    if (s.size() < 16 || s[0] != 'O' || s[1] != 'M') c.fail("not an OpenMesh .om file (no \"OM\" magic)");
    uint32_t n[3];
    std::memcpy(n, s.data() + 4, sizeof n);
    const char* what[3] = {"vertices", "faces", "edges"};
    for (int k = 0; k < 3; ++k)
        if (uint64_t(n[k]) > s.size())
            c.fail("the header declares " + std::to_string(n[k]) + " " + what[k] + ", more than a file of " +
                   std::to_string(s.size()) + " bytes holds");
    return MeshDeclared{};
}

} // namespace

MeshDeclared checkMeshFile(const std::filesystem::path& name, const std::filesystem::path& file, const std::string& format) {
    const std::string data = readAll(name, file);
    Checker c(name, data, format.c_str());
    if (format == "obj") return checkObj(c);
    if (format == "off") return checkOff(c);
    if (format == "stl") return checkStl(c);
    if (format == "ply") return checkPly(c);
    return checkOm(c);
}

} // namespace dmap
