#include "vdbio/mesh_io.h"

#include "vdbio/mesh_check.h"
#include "core/base/errors.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <zlib.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>

namespace dmap {
namespace {

struct DoubleTraits : OpenMesh::DefaultTraits {
    using Point = OpenMesh::Vec3d;
    using Normal = OpenMesh::Vec3d;
};
using PolyMesh = OpenMesh::PolyMesh_ArrayKernelT<DoubleTraits>;

const char* const kFormats[] = {"obj", "ply", "stl", "off", "om"};

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// "x.ply.gz" -> {"ply", true}; "x.OBJ" -> {"obj", false}; unknown -> {"", ...}.
std::pair<std::string, bool> formatOf(const std::filesystem::path& p) {
    std::string ext = lower(p.extension().string());
    bool gz = false;
    if (ext == ".gz") {
        gz = true;
        ext = lower(p.stem().extension().string());
    }
    if (!ext.empty()) ext = ext.substr(1);
    for (const char* f : kFormats)
        if (ext == f) return {ext, gz};
    return {"", gz};
}

/// Removes a temporary file when it goes out of scope.
struct TempFile {
    std::filesystem::path path;
    ~TempFile() {
        std::error_code ec;
        if (!path.empty()) std::filesystem::remove(path, ec);
    }
};

std::string gunzip(const std::filesystem::path& path) {
    gzFile f = gzopen(path.c_str(), "rb");
    if (!f) throw UserError(path.string() + ": cannot open the file for reading");
    std::string out;
    char buf[1 << 16];
    for (;;) {
        const int n = gzread(f, buf, sizeof buf);
        if (n < 0) {
            int code = 0;
            const std::string msg = gzerror(f, &code);
            gzclose(f);
            throw UserError(path.string() + ": is not a valid gzip file (" + msg + ")");
        }
        if (n == 0) break;
        out.append(buf, size_t(n));
        if (out.size() > (size_t(1) << 34)) {
            gzclose(f);
            throw UserError(path.string() + ": decompresses to more than 16 GiB; refusing to read it");
        }
    }
    gzclose(f);
    return out;
}

/// Binary STL: 80-byte header, uint32 count, 50 bytes per triangle. OpenMesh takes a
/// file whose size disagrees with its count for ASCII and misreads it, so check here.
void checkStl(const std::filesystem::path& name, const std::string& head, uint64_t size) {
    size_t i = 0;
    while (i < head.size() && std::isspace(static_cast<unsigned char>(head[i]))) ++i;
    const bool saysSolid = head.compare(i, 5, "solid") == 0;
    bool hasNul = false;
    for (size_t k = 84; k < head.size(); ++k) hasNul |= head[k] == '\0';
    if (size >= 84) {
        uint32_t n = 0;
        std::memcpy(&n, head.data() + 80, 4);
        const uint64_t expect = 84 + 50 * uint64_t(n);
        if (expect == size) return; // a consistent binary STL
        if (!saysSolid || hasNul) {
            std::ostringstream s;
            s << name.string() << ": binary STL header gives " << n << " triangles, which needs " << expect
              << " bytes (84 + 50 per triangle), but the file has " << size
              << " bytes; the file is truncated or corrupt";
            throw UserError(s.str());
        }
        return;
    }
    if (!saysSolid)
        throw UserError(name.string() + ": is neither an ASCII STL (starts with \"solid\") nor a binary STL "
                                        "(84-byte header + 50 bytes per triangle); it has only " +
                        std::to_string(size) + " bytes");
}

std::atomic<unsigned> gTempCounter{0};

/// OpenMesh's OM reader follows its own chunk format (mesh_check.cpp checks only
/// the header) and stops on a malformed chunk with an assertion, which aborts.
/// So an .om file is read once in a child process first: a child that dies (a
/// signal, a sanitizer's status, or no answer within a minute) means a damaged
/// file, reported as such; one that reads it means the read here is safe too.
void readOmInChild(const std::filesystem::path& name, const std::filesystem::path& file) {
    std::cout.flush();
    std::cerr.flush();
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid < 0) throw UserError(name.string() + ": cannot start the process that reads the .om file");
    if (pid == 0) {
        ::alarm(60);
        std::ostringstream sink;
        omerr().disconnect(std::cerr);
        omlog().disconnect(std::cerr);
        omerr().connect(sink);
        omlog().connect(sink);
        PolyMesh pm;
        OpenMesh::IO::Options o;
        const bool ok = OpenMesh::IO::read_mesh(pm, file.string(), o);
        ::_exit(ok ? 0 : 1);
    }
    int st = 0;
    while (::waitpid(pid, &st, 0) < 0)
        if (errno != EINTR) throw UserError(name.string() + ": lost the process that reads the .om file");
    if (WIFSIGNALED(st))
        throw UserError(name.string() + ": cannot be read as om: OpenMesh's reader stopped on it (signal " +
                        std::to_string(WTERMSIG(st)) + "); the file is damaged");
    if (WIFEXITED(st) && WEXITSTATUS(st) > 1)
        throw UserError(name.string() + ": cannot be read as om: OpenMesh's reader failed on it (status " +
                        std::to_string(WEXITSTATUS(st)) + "); the file is damaged");
}

} // namespace

void writeMeshFile(const std::filesystem::path& path, const TriangleMesh& mesh, bool binary) {
    PolyMesh pm;
    std::vector<PolyMesh::VertexHandle> vh;
    vh.reserve(mesh.points.size());
    for (const auto& p : mesh.points) vh.push_back(pm.add_vertex(PolyMesh::Point(p[0], p[1], p[2])));
    omerr().disconnect(std::cerr); // non-manifold faces are re-added with copies; fine for a writer
    for (const auto& t : mesh.triangles) pm.add_face(vh[t[0]], vh[t[1]], vh[t[2]]);
    omerr().connect(std::cerr);
    OpenMesh::IO::Options o;
    if (binary) o += OpenMesh::IO::Options::Binary;
    if (!OpenMesh::IO::write_mesh(pm, path.string(), o)) throw UserError(path.string() + ": cannot write the mesh");
}

bool isMeshPath(const std::filesystem::path& path) { return !formatOf(path).first.empty(); }

TriangleMesh readMeshFile(const std::filesystem::path& path, MeshFileInfo* info) {
    const auto [format, gz] = formatOf(path);
    if (format.empty())
        throw UserError(path.string() + ": unknown mesh extension; valid: .obj, .ply, .stl, .off, .om, each optionally .gz");
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw UserError(path.string() + ": no such file");
    const uint64_t fileSize = std::filesystem::file_size(path, ec);
    if (fileSize == 0) throw UserError(path.string() + ": the file is empty; a mesh file needs vertices and faces");

    TempFile temp;
    std::filesystem::path readPath = path;
    if (gz) {
        const std::string data = gunzip(path);
        if (data.empty()) throw UserError(path.string() + ": is empty after decompression; a mesh file needs vertices and faces");
        if (format == "stl") checkStl(path, data.substr(0, 4096), data.size());
        temp.path = std::filesystem::temp_directory_path() /
                    ("dmap-mesh-" + std::to_string(::getpid()) + "-" + std::to_string(gTempCounter++) + "." + format);
        std::ofstream os(temp.path, std::ios::binary);
        os.write(data.data(), std::streamsize(data.size()));
        os.close();
        if (!os) throw UserError(temp.path.string() + ": cannot write the decompressed copy of " + path.string());
        readPath = temp.path;
    } else if (format == "stl") {
        std::ifstream is(path, std::ios::binary);
        std::string head(4096, '\0');
        is.read(head.data(), std::streamsize(head.size()));
        head.resize(size_t(is.gcount()));
        checkStl(path, head, fileSize);
    }

    const MeshDeclared declared = checkMeshFile(path, readPath, format);
    if (format == "om") readOmInChild(path, readPath);
    PolyMesh pm;
    std::ostringstream messages;
    OpenMesh::IO::Options ropt; // default: read geometry only
    omerr().disconnect(std::cerr);
    omlog().disconnect(std::cerr);
    omerr().connect(messages);
    omlog().connect(messages);
    bool ok = false;
    try {
        ok = OpenMesh::IO::read_mesh(pm, readPath.string(), ropt);
    } catch (const std::exception& e) {
        messages << e.what();
    }
    omerr().disconnect(messages);
    omlog().disconnect(messages);
    omerr().connect(std::cerr);
    omlog().connect(std::cerr);
    std::string log = messages.str();
    while (!log.empty() && std::isspace(static_cast<unsigned char>(log.back()))) log.pop_back();
    if (!ok)
        throw UserError(path.string() + ": cannot be read as " + format + (gz ? " (gzip)" : "") +
                        (log.empty() ? std::string() : ": " + log));
    if (log.find("invalid vertex index") != std::string::npos)
        throw UserError(path.string() + ": a face refers to a vertex index out of range (the file has " +
                        std::to_string(pm.n_vertices()) + " vertices)");
    size_t equalVertexFaces = 0;
    for (size_t pos = log.find("equal vertices"); pos != std::string::npos; pos = log.find("equal vertices", pos + 1))
        ++equalVertexFaces;
    if (declared.faces >= 0 && int64_t(pm.n_faces() + equalVertexFaces) < declared.faces)
        throw UserError(path.string() + ": the file declares " + std::to_string(declared.faces) +
                        " faces but only " + std::to_string(pm.n_faces() + equalVertexFaces) +
                        " could be read; the others refer to vertex indices out of range (the file has " +
                        std::to_string(pm.n_vertices()) + " vertices) or are malformed");

    TriangleMesh mesh;
    mesh.points.resize(pm.n_vertices());
    for (const auto vh : pm.vertices()) {
        const auto& p = pm.point(vh);
        mesh.points[size_t(vh.idx())] = openvdb::Vec3d(p[0], p[1], p[2]);
    }
    uint64_t polygons = 0;
    std::vector<uint32_t> fv;
    // OM files store connectivity as it is: each face's loop is walked with every
    // handle checked before it is followed (the other readers build it themselves).
    const int nh = int(pm.n_halfedges()), nvert = int(pm.n_vertices());
    for (const auto fh : pm.faces()) {
        ++polygons;
        fv.clear();
        const auto h0 = pm.halfedge_handle(fh);
        auto h = h0;
        do {
            if (h.idx() < 0 || h.idx() >= nh || fv.size() > size_t(nh))
                throw UserError(path.string() + ": face " + std::to_string(fh.idx()) + " has a broken half-edge loop; the file is damaged");
            const int v = pm.to_vertex_handle(h).idx();
            if (v < 0 || v >= nvert)
                throw UserError(path.string() + ": face " + std::to_string(fh.idx()) + " refers to vertex index " + std::to_string(v) +
                                ", out of range (the file has " + std::to_string(nvert) + " vertices)");
            fv.push_back(uint32_t(v));
            h = pm.next_halfedge_handle(h);
        } while (h != h0);
        for (size_t k = 1; k + 1 < fv.size(); ++k) mesh.triangles.emplace_back(fv[0], fv[k], fv[k + 1]);
    }
    if (mesh.triangles.empty())
        throw UserError(path.string() + ": contains no faces (" + std::to_string(pm.n_vertices()) +
                        " vertices, 0 polygons); a surface needs at least one triangle");
    for (size_t i = 0; i < mesh.points.size(); ++i) {
        const auto& p = mesh.points[i];
        if (!(std::abs(p[0]) <= kMaxMeshCoordinate && std::abs(p[1]) <= kMaxMeshCoordinate &&
              std::abs(p[2]) <= kMaxMeshCoordinate)) {
            std::ostringstream s;
            s << path.string() << ": vertex " << i << " has a non-finite or huge coordinate (" << p[0] << ", " << p[1]
              << ", " << p[2] << "); every coordinate must be a finite number of at most " << kMaxMeshCoordinate
              << " in magnitude";
            throw UserError(s.str());
        }
    }
    if (info) {
        info->format = format;
        info->compressed = gz;
        info->polygons = polygons;
        info->droppedFaces = equalVertexFaces;
    }
    return mesh;
}

} // namespace dmap
