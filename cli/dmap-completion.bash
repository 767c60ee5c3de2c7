# bash completion for dmap (installed as share/bash-completion/completions/dmap).
# tests/check_cli_docs.py checks that every option of every command's --help is here.
_dmap() {
    local cur prev cmd i
    cur=${COMP_WORDS[COMP_CWORD]}
    prev=${COMP_WORDS[COMP_CWORD-1]}
    cmd=
    for ((i = 1; i < COMP_CWORD; i++)); do
        case ${COMP_WORDS[i]} in convert|render|sweep|info) cmd=${COMP_WORDS[i]}; break ;; esac
    done
    local input="--sign --mesh-engine --up-axis --label --labels --threshold --method --iterations --dims --spacing --type"
    local build="--voxel-size --resolution --half-width --encoding"
    local opts
    case $cmd in
        convert) opts="-o --output --report --quiet --threads --grid --iso --codec --shard --skip-existing $build $input --help" ;;
        render) opts="-o --output --png --frames --shard --skip-existing --res --samples --eye --look-at --up --fov
                      --projection --ortho-width --grid --aov --depth --float --report --debug-pixel --quiet
                      --no-irregular-fallback --threads --normals $build $input --help" ;;
        sweep) opts="-o --output --vary --repeat --render --no-plots --quiet --help" ;;
        info) opts="--json --help" ;;
        *) COMPREPLY=($(compgen -W "convert render sweep info --threads --version --help" -- "$cur")); return ;;
    esac
    case $prev in
        --encoding) COMPREPLY=($(compgen -W "float half fp16 fp8" -- "$cur")); return ;;
        --sign) COMPREPLY=($(compgen -W "auto flood winding unsigned" -- "$cur")); return ;;
        --mesh-engine) COMPREPLY=($(compgen -W "dmap openvdb" -- "$cur")); return ;;
        --up-axis) COMPREPLY=($(compgen -W "y z" -- "$cur")); return ;;
        --codec) COMPREPLY=($(compgen -W "none zip blosc" -- "$cur")); return ;;
        --method) COMPREPLY=($(compgen -W "auto cesn cesn-paper naive crossings gaussian edt" -- "$cur")); return ;;
        --type) COMPREPLY=($(compgen -W "u8 u16 f32" -- "$cur")); return ;;
        --projection) COMPREPLY=($(compgen -W "perspective orthographic" -- "$cur")); return ;;
        --depth) COMPREPLY=($(compgen -W "ray planar" -- "$cur")); return ;;
        --aov) COMPREPLY=($(compgen -W "depth normal error irregular depth,normal depth,normal,error,irregular" -- "$cur")); return ;;
        --normals) COMPREPLY=($(compgen -W "distance binary gaussian7 gaussian13 gaussian19" -- "$cur")); return ;;
        --shard) COMPREPLY=($(compgen -W "slurm" -- "$cur")); return ;;
        --vary) COMPREPLY=($(compgen -W "voxel-size= resolution= encoding= half-width= method= normals= samples= threads=" -- "$cur")); return ;;
        -o|--output|--report|--png) COMPREPLY=($(compgen -f -- "$cur")); return ;;
    esac
    if [[ $cur == -* ]]; then
        COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    else
        COMPREPLY=($(compgen -f -X '!*.@(json|vdb|nvdb|obj|ply|stl|off|om|gz|nii|nrrd|nhdr|raw)' -- "$cur") $(compgen -d -- "$cur"))
    fi
}
complete -F _dmap dmap
