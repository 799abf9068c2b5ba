// tools/threejs_view/serve.js ROOT PORT GLB — serves ROOT (page.html, node_modules) and GLB as
// /clip.glb on 127.0.0.1:PORT until killed.
"use strict";
const http = require("http"), fs = require("fs"), path = require("path");
const [root, port, glb] = [process.argv[2], +process.argv[3], process.argv[4]];
const types = { ".html": "text/html", ".js": "text/javascript", ".glb": "model/gltf-binary" };
http.createServer((req, res) => {
  const url = decodeURIComponent(req.url.split("?")[0]);
  const file = url === "/clip.glb" ? glb : path.join(root, path.normalize(url).replace(/^(\.\.[/\\])+/, ""));
  fs.readFile(file, (err, data) => {
    if (err) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, { "Content-Type": types[path.extname(file)] || "application/octet-stream" });
    res.end(data);
  });
}).listen(port, "127.0.0.1");
