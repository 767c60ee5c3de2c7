// The program of the link check in render/CMakeLists.txt: it only has to link.
int main() { return 0; }
