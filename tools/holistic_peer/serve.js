// serve.js ROOT PORT — static files from ROOT on 127.0.0.1 only (never another interface).
'use strict';
const http = require('http'), fs = require('fs'), path = require('path');
const root = path.resolve(process.argv[2]);
const port = Number(process.argv[3] || 8771);
const mime = {'.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm', '.json': 'application/json',
              '.png': 'image/png', '.jpg': 'image/jpeg', '.data': 'application/octet-stream',
              '.binarypb': 'application/octet-stream', '.tflite': 'application/octet-stream'};
http.createServer((req, res) => {
  const rel = decodeURIComponent(new URL(req.url, 'http://127.0.0.1').pathname);
  const file = path.resolve(root, '.' + rel);
  if (!file.startsWith(root + path.sep)) { res.writeHead(403); res.end(); return; }
  fs.readFile(file, (err, buf) => {
    if (err) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, {'Content-Type': mime[path.extname(file)] || 'application/octet-stream', 'Cache-Control': 'no-store'});
    res.end(buf);
  });
}).listen(port, '127.0.0.1', () => console.log('serve.js: ' + root + ' on 127.0.0.1:' + port));
